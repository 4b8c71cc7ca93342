"""Frequency plans: which perturbation frequencies ``fp`` (Hz) a sweep measures.

Frequencies are held as exact decimals (:class:`fractions.Fraction`), so the FFT window and
the bin of every tone follow without floating-point drift: a plan whose frequencies are all
multiples of 0.5 Hz (and f1 too) needs a 2 s window, and ``fp * window`` is an exact integer.

Three kinds of plan (seed section III-B, "frequency range setting"):

* ``seed``: (-1000, 1000) Hz, dense where the seed asks for it, coarser elsewhere
  (:data:`SEED_BANDS`);
* uniform: ``fmin, fmin + df, ..., fmax``;
* explicit: ``"5,55.5,-300"`` or ``"start:stop:step"`` (both ends included), the syntax of
  ``apsam linearize --freqs``.

``fp = f1`` cannot be measured (a tone at f1 is the operating point itself, and its coupled
frequency ``2 f1 - fp`` is f1 again, so the two injections coincide): it is left out of every
plan and the reason recorded in :attr:`FrequencyPlan.excluded`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterable
from fractions import Fraction

from emt.freqs import parse_freqs_exact as parse_freqs
from emt.freqs import to_fraction

from .errors import InputError

#: The seed plan as (start, stop, step) bands in Hz, both ends included. 1 Hz in (0, 100) Hz
#: where the DFIG's sub- and super-synchronous modes live (the seed asks for "as dense as
#: possible" there; 1 Hz is the seed's own FS interval); 5 Hz out to (-200, 200) Hz where the
#: controllers still shape Y; 10 Hz beyond, where Y is close to the machine's inductive
#: branch and varies slowly. The (0, 100) band is symmetric about f1 = 50 Hz and the 5 Hz
#: and 10 Hz bands map onto each other under fp -> 2 f1 - fp, so the mirror relation halves
#: the runs (see :mod:`sweep.injection`).
SEED_BANDS = (
    ("-1000", "-210", "10"),
    ("-200", "-5", "5"),
    ("0", "100", "1"),
    ("105", "200", "5"),
    ("210", "1000", "10"),
)

#: Reason recorded for a frequency left out of a plan.
REASON_F1 = "fp = f1: the tone would be the operating point itself and its coupled frequency " \
    "2 f1 - fp = f1 the same tone, so the two injections are not independent"


def frac_gcd(values: Iterable[Fraction]) -> Fraction:
    """Greatest common divisor of exact decimals (0 if all are 0): the finest grid, in Hz,
    on which every value lies. Integer arithmetic: the gcd of the numerators over the
    common denominator."""
    vals = [v if isinstance(v, Fraction) else Fraction(v) for v in values]
    if not vals:
        return Fraction(0)
    den = math.lcm(*(v.denominator for v in vals))
    return Fraction(math.gcd(*(v.numerator * (den // v.denominator) for v in vals)), den)


@dataclasses.dataclass(frozen=True)
class FrequencyPlan:
    """The perturbation frequencies of a sweep.

    Parameters
    ----------
    freqs : tuple of Fraction
        Perturbation frequencies ``fp`` in Hz, strictly increasing, ``f1`` excluded.
    f1_hz : Fraction
        Fundamental frequency in Hz.
    name : str
        How the plan was made (``"seed"``, ``"uniform df=1 fmin=-1000 fmax=1000"``, ...).
    excluded : tuple of (str, str)
        Frequencies asked for but left out (exact decimal as text, reason).
    """

    freqs: tuple[Fraction, ...]
    f1_hz: Fraction
    name: str
    excluded: tuple[tuple[str, str], ...] = ()

    def __len__(self) -> int:
        return len(self.freqs)

    @property
    def freq_hz(self):
        """The frequencies as a float array (Hz), for output."""
        import numpy as np

        return np.array([float(f) for f in self.freqs])

    @property
    def resolution_hz(self) -> Fraction:
        """The finest grid (Hz) holding every fp, every ``2 f1 - fp`` and f1."""
        return frac_gcd([*self.freqs, self.f1_hz])

    @functools.cached_property
    def grid(self) -> tuple[Fraction, tuple[int, ...], int]:
        """``(g, k, k1)``: the plan on its common grid, ``freqs[i] = k[i] g`` and
        ``f1 = k1 g`` (``g`` = :attr:`resolution_hz`, Hz), for exact integer planning."""
        g = self.resolution_hz
        gn, gd = g.numerator, g.denominator
        ks = tuple(f.numerator * gd // (gn * f.denominator) for f in self.freqs)
        f1 = self.f1_hz
        return g, ks, f1.numerator * gd // (gn * f1.denominator)

    @property
    def window_s(self) -> Fraction:
        """Shortest FFT window (s) holding an integer number of periods of f1, every fp and
        every ``2 f1 - fp``: the inverse of :attr:`resolution_hz` (1 Hz -> 1 s, 0.5 Hz ->
        2 s)."""
        return 1 / self.resolution_hz

    def to_meta(self) -> dict:
        """JSON-ready description (frequencies as exact decimal strings)."""
        return {
            "name": self.name,
            "n": len(self.freqs),
            "f1_hz": str(self.f1_hz),
            "resolution_hz": str(self.resolution_hz),
            "excluded": [{"freq_hz": f, "reason": r} for f, r in self.excluded],
        }


def make_plan(freqs: Iterable, f1_hz, name: str) -> FrequencyPlan:
    """A plan from any frequencies: sorted, duplicates merged, f1 left out (and recorded).

    Raises
    ------
    InputError
        If nothing is left to measure or f1 is not positive.
    """
    f1 = to_fraction(f1_hz, "f1_hz")
    if f1 <= 0:
        raise InputError(f"f1_hz must be positive, got {f1}")
    fs = sorted({to_fraction(f) for f in freqs})
    excluded = tuple((str(f), REASON_F1) for f in fs if f == f1)
    kept = tuple(f for f in fs if f != f1)
    if not kept:
        raise InputError(f"frequency plan {name!r} has no frequency to measure")
    return FrequencyPlan(kept, f1, name, excluded)


def seed_plan(f1_hz=50) -> FrequencyPlan:
    """The seed plan over [-1000, 1000] Hz (:data:`SEED_BANDS`), f1 left out."""
    freqs: list[Fraction] = []
    for start, stop, step in SEED_BANDS:
        freqs.extend(parse_freqs(f"{start}:{stop}:{step}"))
    return make_plan(freqs, f1_hz, "seed")


def uniform_plan(df_hz, fmin_hz="-1000", fmax_hz="1000", f1_hz=50) -> FrequencyPlan:
    """``fmin, fmin + df, ..., <= fmax`` (Hz), f1 left out.

    Raises
    ------
    InputError
        If ``df`` is not positive or ``fmax < fmin``.
    """
    df = to_fraction(df_hz, "--df")
    lo = to_fraction(fmin_hz, "--fmin")
    hi = to_fraction(fmax_hz, "--fmax")
    if df <= 0:
        raise InputError(f"--df must be positive, got {df}")
    if hi < lo:
        raise InputError(f"--fmax ({hi}) is below --fmin ({lo})")
    freqs = parse_freqs(f"{lo}:{hi}:{df}")
    return make_plan(freqs, f1_hz, f"uniform df={df} fmin={lo} fmax={hi}")


def explicit_plan(spec: str, f1_hz=50) -> FrequencyPlan:
    """The frequencies of ``--freqs SPEC`` (see :func:`parse_freqs`), f1 left out."""
    return make_plan(parse_freqs(spec), f1_hz, f"freqs {spec}")
