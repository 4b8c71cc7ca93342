"""The device seam: what a converter model provides so that the time-domain runs, the
sweep rig, the linearisation, validation, studies and calibration can use it unchanged.

A device is a sub-package ``emt.devices.<name>`` whose ``DEVICE`` object implements
:class:`Device`, plus one scenario file ``emt/scenarios/<scenario>.toml`` whose
``[scenario]`` table says ``device = "<kind>"`` (``DEVICE.kind``; the sub-package is named
after it without hyphens); :func:`device` finds it by that kind, so nothing else needs an
edit. The DFIG (``emt.devices.dfig``), the sweep
tests' exact toy (``emt.devices.toy``) and the grid-following 2-level VSC
(``emt.devices.vsc2l``) are such devices.

Conventions every device follows (they are what the sweep and ``apsam`` assume):

* Frames: SI, space vectors of peak phase magnitude; the dq frame is the rig's source frame
  ``x_dq = x_ab exp(-j w1 t)``, q leading d. abc waveforms follow from ``x_ab``.
* The *terminal* is the device's measurement point (where the sweep injects and where the
  network attaches). Terminal current is counted **into the device**.
* The network seen from the terminal is a series R-L(-C) to an infinite bus
  (:class:`emt.network.SeriesBranch`, SI on the terminal's voltage level).
* ``run_terminal`` is the sweep rig: the device alone against an ideal source at its
  grid-connected operating point's terminal voltage plus the given tones.
* ``terminal_state_space`` is the linearised device alone: input the terminal voltage
  (d, q; V), output the current into the device (d, q; A), in the same dq frame (d axis on
  the operating point's bus frame, as in ``run_terminal``).
* ``closed_loop`` is the linearised device + network; its eigenvalues are dq-frame poles.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.util
import pkgutil
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from .errors import InputError

#: Package holding one sub-package per device.
DEVICES_PACKAGE = "emt.devices"

#: Kind of a scenario file without ``[scenario] device`` (every file before the seam).
DEFAULT_KIND = "dfig"


@dataclasses.dataclass(frozen=True)
class RigInfo:
    """The few numbers the sweep rig needs about a device.

    Attributes
    ----------
    f1_hz : float
        Fundamental frequency, Hz.
    v_base_v : float
        Rated terminal space-vector peak, V (the base of the sweep's pu amplitude).
    dt_s, dt_max_s : float
        Default and largest RK4 step the device model tolerates, s.
    settle_s : float
        Settling time of a perturbed run before its FFT window, s.
    step_cpu_s, tone_cpu_s : float
        Measured CPU time of one step with one tone and of each further tone, s (the
        executor's cost estimate).
    i_base_a : float
        Rated terminal current, space-vector peak, A (the base of per-unit current
        amplitudes, e.g. of a validation's ringdown); 0 when the device declares none.
    """

    f1_hz: float
    v_base_v: float
    dt_s: float
    dt_max_s: float
    settle_s: float
    step_cpu_s: float = 3e-7
    tone_cpu_s: float = 3e-9
    i_base_a: float = 0.0


@dataclasses.dataclass(frozen=True)
class TerminalRun:
    """A run of the device alone against an ideal source (the sweep rig).

    Attributes
    ----------
    t : ndarray (n,)
        Time, s.
    v_ab, i_ab : ndarray (n,), complex
        Terminal voltage (V) and current into the device (A), stationary frame.
    diverged : bool
    diverged_state : str or None
        Name of the state that left its bound or became non-finite.
    t_stop : float
        Time the run ended, s.
    """

    t: np.ndarray
    v_ab: np.ndarray
    i_ab: np.ndarray
    diverged: bool = False
    diverged_state: str | None = None
    t_stop: float = 0.0


@dataclasses.dataclass(frozen=True)
class StateSpace:
    """A linear model ``dx = A x + B u``, ``y = C x + D u`` (SI; ``states`` names x)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    states: tuple[str, ...]

    def transfer(self, s) -> np.ndarray:
        """``C (sI - A)^-1 B + D`` at complex ``s`` (rad/s), shape ``(n, ny, nu)``."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        eye = np.eye(self.a.shape[0])
        out = np.empty((s.size, self.c.shape[0], self.b.shape[1]), dtype=complex)
        for k, sk in enumerate(s):
            out[k] = self.c @ np.linalg.solve(sk * eye - self.a, self.b) + self.d
        return out


class Device(Protocol):
    """A converter model behind the seam (one module-level ``DEVICE`` per sub-package).

    ``params`` below is an instance of :attr:`params_type`, a frozen dataclass whose fields
    are parameter groups (frozen dataclasses whose fields carry ``unit``, ``doc``,
    ``source`` metadata, see :mod:`emt.parameters`). ``op`` is the device's own operating
    point object (solved once and handed back to every call).
    """

    kind: str
    description: str
    params_type: type
    #: One override name that sets several fields, e.g. ``{("rsc", "kp"): ("kp_d", "kp_q")}``.
    aliases: Mapping[tuple[str, str], tuple[str, ...]]

    def rig_info(self, params) -> RigInfo: ...

    def operating_point(self, params) -> Any:
        """Solved grid-connected equilibrium; has ``summary() -> dict`` (JSON-ready) and
        ``v_terminal`` (complex terminal voltage, bus dq frame, V)."""

    def run_terminal(self, params, t_end: float, *, dt: float, tones_hz: Sequence[float],
                     tone_phasors: Sequence[complex], t_record: float = 0.0,
                     decimate: int = 1, op=None) -> TerminalRun: ...

    def simulate(self, params, t_end: float, *, dt: float | None = None, events=(),
                 decimate: int | None = None, op=None) -> Any:
        """Grid-connected run from the operating point: an object with ``t``,
        ``channels`` (name -> array, including ``i_a``, ``i_b``, ``i_c`` in A and the bus
        dq quantities), ``diverged``, ``diverged_state``, ``t_stop`` and ``meta``."""

    def terminal_state_space(self, params, op=None) -> StateSpace: ...

    def closed_loop(self, params, op=None) -> tuple[np.ndarray, tuple[str, ...]]:
        """``(A, state_names)`` of device + network, dq frame, SI."""

    def network(self, params) -> Any:
        """The series branch from the terminal to the infinite bus
        (:class:`emt.network.SeriesBranch`)."""

    # Optional: ``operating_checks(params, op) -> list[emt.checks.Check]``, the device's
    # ratings and model-validity checks at its operating point (:mod:`emt.checks`).


def _package_of(kind: str) -> str:
    """The sub-package of a device kind: its name without hyphens (``vsc-2l`` -> ``vsc2l``)."""
    return f"{DEVICES_PACKAGE}.{kind.replace('-', '')}"


@functools.cache
def device_modules() -> dict[str, str]:
    """``{kind: module}`` of every device sub-package in :data:`DEVICES_PACKAGE` (each one
    imported to read ``DEVICE.kind``: for listings and error messages, not for a lookup)."""
    pkg = importlib.import_module(DEVICES_PACKAGE)
    out = {}
    for info in pkgutil.iter_modules(pkg.__path__):
        if not info.ispkg:
            continue
        name = f"{DEVICES_PACKAGE}.{info.name}"
        dev = getattr(importlib.import_module(name), "DEVICE", None)
        if dev is not None:
            out[dev.kind] = name
    return out


def device(kind: str) -> Device:
    """The ``DEVICE`` object of a device kind: only its own sub-package is imported
    (:func:`_package_of`).

    Raises
    ------
    InputError
        If no device sub-package declares that kind.
    """
    name = _package_of(str(kind))
    dev = None
    if name.rpartition(".")[2].isidentifier() and importlib.util.find_spec(name) is not None:
        dev = getattr(importlib.import_module(name), "DEVICE", None)
    if dev is None or dev.kind != kind:
        raise InputError(f"unknown device {kind!r} (devices: "
                         f"{', '.join(sorted(device_modules()))})")
    return dev
