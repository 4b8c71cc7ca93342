"""Frequency lists from text: ``"5,55.5,-300"`` or ``"start:stop:step"`` (Hz).

Parsed with exact decimals (:class:`decimal.Decimal`), so ``"0:1:0.1"`` gives exactly
``0.0, 0.1, ..., 1.0`` (each value the float nearest to the decimal, no accumulated drift);
a range includes ``stop`` when it falls on the grid.
"""

from __future__ import annotations

from decimal import Decimal, InvalidOperation

import numpy as np

from apsam.errors import InputError

#: Refuse ranges longer than this (a typo such as a step of 1e-9 Hz).
MAX_POINTS = 10_000_000


def _number(text: str, spec: str) -> Decimal:
    try:
        value = Decimal(text.strip())
    except InvalidOperation:
        raise InputError(f"frequency spec {spec!r}: {text.strip()!r} is not a number") from None
    if not value.is_finite():
        raise InputError(f"frequency spec {spec!r}: {text.strip()!r} is not finite")
    return value


def parse_freqs(spec: str) -> np.ndarray:
    """Parse a frequency spec into a float array (Hz), in the order given.

    Parameters
    ----------
    spec : str
        Comma list ``"5,55.5,-300"`` or range ``"start:stop:step"`` (step > 0 for
        start <= stop, < 0 for start >= stop).

    Raises
    ------
    InputError
        Empty or malformed spec, zero or wrong-signed step, repeated frequency.
    """
    text = str(spec).strip()
    if not text:
        raise InputError("frequency spec is empty")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise InputError(f"frequency range {spec!r} must be start:stop:step")
        start, stop, step = (_number(p, spec) for p in parts)
        if step == 0 or (stop - start) * step < 0:
            raise InputError(f"frequency range {spec!r}: step must be non-zero and point "
                             "from start to stop")
        n = int((stop - start) / step) + 1
        if n > MAX_POINTS:
            raise InputError(f"frequency range {spec!r} has {n} points (max {MAX_POINTS})")
        values = [float(start + k * step) for k in range(n)]
    else:
        values = [float(_number(p, spec)) for p in text.split(",")]
    f = np.array(values, dtype=float)
    if np.unique(f).size != f.size:
        raise InputError(f"frequency spec {spec!r} repeats a frequency")
    return f
