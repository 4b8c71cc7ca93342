"""The computations and figures behind the teaching notebooks in ``docs/notebooks/``.

Every interactive cell of a notebook calls one plain function of this module (a *callback*:
numbers in, a :class:`matplotlib.figure.Figure` out, or a dict of numbers), so that what a
student sees is tested in ``tests/test_lessons.py`` like any other code, and the notebooks
stay short. :func:`interactive` puts a callback behind ``ipywidgets`` sliders when they are
installed (``pip install "apsam[teach]"``) and otherwise shows the callback's result at its
default values (the static fallback), so every notebook also runs without widgets.

The lessons themselves are in :mod:`apsam.app.lessons_synthetic` (lessons 1-3) and
:mod:`apsam.app.lessons_dfig` (lessons 4 and 5); every name is re-exported here, so a
notebook imports this module only.

It lives in the package (not beside the notebooks) so that a notebook imports it wherever it
is opened from, with no path manipulation, and an installed ``apsam`` brings its lessons
along. Like the rest of :mod:`apsam` it does not import :mod:`emt` or :mod:`sweep` at module
level: only the lessons on the simulated DFIG (the ``sim_*``, ``dfig_*``, ``hil_*`` and
``compensation_*`` functions) need the simulator, and import it when called.

Only the project's public API is used: :mod:`apsam.assess` (the fields ``stable``,
``rhp_zeros``, ``resolved``, ``warnings``, ``critical_pole``, ``crossings``),
:mod:`apsam.synthetic`, :mod:`apsam.critical_pole`, :mod:`apsam.idta`, :mod:`apsam.plots`,
:mod:`apsam.grid`, :mod:`apsam.msd`, and ``emt``'s and ``sweep``'s public functions.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path

from apsam.app.lessons_dfig import *  # noqa: F403 - the lessons' public names, re-exported
from apsam.app.lessons_dfig import __all__ as _DFIG_NAMES
from apsam.app.lessons_synthetic import *  # noqa: F403
from apsam.app.lessons_synthetic import __all__ as _SYNTHETIC_NAMES
from apsam.app.seed_tables import REPO_ROOT, SEED_TABLES_REL

#: Set this environment variable to "1" to force the static fallback (the tests do).
STATIC_ENV = "APSAM_LESSONS_STATIC"


# --------------------------------------------------------------------------------------------
# Widgets or the static fallback
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Slider:
    """A numeric control: ``value`` in ``[lo, hi]`` by ``step`` (units of the callback's
    parameter)."""

    lo: float
    hi: float
    step: float
    value: float
    description: str = ""


@dataclasses.dataclass(frozen=True)
class Choice:
    """A control choosing one of ``options``; ``value`` is the default."""

    options: tuple
    value: object
    description: str = ""


def widgets_available() -> bool:
    """True when ``ipywidgets`` can be imported and :data:`STATIC_ENV` is not "1"."""
    if os.environ.get(STATIC_ENV, "") == "1":
        return False
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


def defaults(controls: dict) -> dict:
    """The default value of every control, ``{name: value}``."""
    return {name: c.value for name, c in controls.items()}


def _widget(name: str, control):
    import ipywidgets as w

    label = control.description or name
    if isinstance(control, Choice):
        return w.Dropdown(options=list(control.options), value=control.value, description=label)
    return w.FloatSlider(min=control.lo, max=control.hi, step=control.step, value=control.value,
                         description=label, continuous_update=False)


def _display(obj) -> None:
    """IPython's display where there is one (a notebook), else nothing."""
    try:
        from IPython.display import display
    except ImportError:  # pragma: no cover - IPython comes with every kernel
        return
    display(obj)


def interactive(func: Callable, controls: dict, *, use_widgets: bool | None = None,
                show: bool = True, **fixed):
    """Show ``func(**fixed, **controls)`` behind sliders, or once at the defaults.

    Parameters
    ----------
    func : callable
        The callback; returns a Figure (or anything IPython can display).
    controls : dict
        ``{parameter name: Slider or Choice}``.
    use_widgets : bool, optional
        Force (True) or refuse (False) widgets; default :func:`widgets_available`.
    show : bool
        Display the widget or the static result (in a notebook).
    **fixed
        Further keyword arguments passed unchanged (e.g. measured data).

    Returns
    -------
    ipywidgets.interactive or object
        The widget (its ``result`` is the callback's last result) or, in the static
        fallback, the callback's result at the defaults.
    """
    if use_widgets is None:
        use_widgets = widgets_available()
    if not use_widgets:
        print("static figure at the default values (for sliders: pip install "
              "\"apsam[teach]\" and re-run)")
        result = func(**fixed, **defaults(controls))
        if show:
            _display(result)
        return result
    import ipywidgets as w

    def call(**kw):
        result = func(**fixed, **kw)
        _display(result)  # inside the widget's output area
        return result

    ui = w.interactive(call, **{n: _widget(n, c) for n, c in controls.items()})
    if show:
        _display(ui)
    return ui


def seed_table(name: str, root: Path | None = None) -> dict | None:
    """One of the seed's transcribed tables, or None (with a message) when the file is absent.

    The file is outside the repository (``../shared/reference/seed_tables.json`` from the
    repository root) and is never copied into it; the notebooks use it only where present.
    """
    base = REPO_ROOT if root is None else Path(root)
    path = base / SEED_TABLES_REL
    if not path.is_file():
        print(f"the seed's tables are not on this machine ({path}): skipping the comparison "
              "with the seed's printed values")
        return None
    import json

    return json.loads(path.read_text()).get(name)


__all__ = ["STATIC_ENV", "SEED_TABLES_REL", "Choice", "Slider", "defaults", "interactive",
           "seed_table", "widgets_available", *_SYNTHETIC_NAMES, *_DFIG_NAMES]
