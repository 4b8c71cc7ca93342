"""Frequency lists from text: ``"5,55.5,-300"``, ``"start:stop:step"`` or a comma list
mixing both (``"-10:10:1,200,300"``), in Hz.

:func:`parse_freqs_exact` parses them as exact decimals (:class:`fractions.Fraction`), so
``"0:1:0.1"`` gives exactly ``0, 1/10, ..., 1`` (no accumulated drift) and a range includes
``stop`` when it falls on the grid; :func:`parse_freqs` is the same list as floats (each the
float nearest to the exact value). :mod:`sweep.plan` builds its plans on the exact parser.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from emt.errors import InputError

__all__ = ["MAX_POINTS", "parse_freqs", "parse_freqs_exact", "to_fraction"]

#: Refuse a range longer than this (a typo such as a step of 1e-9 Hz).
MAX_POINTS = 1_000_000


def to_fraction(text, what: str = "frequency") -> Fraction:
    """An exact decimal from a string, int or Fraction (floats go through their repr).

    Raises
    ------
    InputError
        When ``text`` is not a finite decimal number, naming ``what``.
    """
    if isinstance(text, Fraction):
        return text
    if isinstance(text, int):
        return Fraction(text)
    s = repr(text) if isinstance(text, float) else str(text).strip()
    try:
        value = Fraction(s)
    except (ValueError, ZeroDivisionError):
        raise InputError(f"{what} {s!r} is not a decimal number") from None
    return value


def parse_freqs_exact(spec: str) -> list[Fraction]:
    """Frequencies (Hz, exact) from ``"5,55.5,-300"`` or ``"start:stop:step"``, in the order
    given.

    A range includes both ends when ``stop - start`` is a whole number of steps (step > 0
    for start <= stop, < 0 for start >= stop); items of a comma list may themselves be
    ranges (``"-10:10:1,200,300"``). Repeated frequencies are kept.

    Raises
    ------
    InputError
        On an empty spec or item, a non-number, a zero or wrongly signed step, or a range of
        more than :data:`MAX_POINTS` frequencies, naming the item.
    """
    text = str(spec).strip()
    if not text:
        raise InputError("--freqs: empty frequency list")
    out: list[Fraction] = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise InputError(f"--freqs {spec!r}: empty item")
        if ":" in item:
            parts = item.split(":")
            if len(parts) != 3:
                raise InputError(f"--freqs item {item!r}: a range is start:stop:step")
            start, stop, step = (to_fraction(p, f"--freqs item {item!r}:") for p in parts)
            if step == 0 or (stop - start) * step < 0:
                raise InputError(f"--freqs item {item!r}: step must be non-zero and go from "
                                 "start towards stop")
            count = math.floor((stop - start) / step)
            if count > MAX_POINTS:
                raise InputError(f"--freqs item {item!r}: more than a million frequencies")
            out.extend(start + k * step for k in range(count + 1))
        else:
            out.append(to_fraction(item, "--freqs item"))
    return out


def parse_freqs(spec: str) -> np.ndarray:
    """Parse a frequency spec into a float array (Hz), in the order given.

    Parameters
    ----------
    spec : str
        As :func:`parse_freqs_exact`.

    Raises
    ------
    InputError
        As :func:`parse_freqs_exact`, and on a repeated frequency.
    """
    f = np.array([float(v) for v in parse_freqs_exact(spec)], dtype=float)
    if np.unique(f).size != f.size:
        raise InputError(f"frequency spec {spec!r} repeats a frequency")
    return f
