"""The Sanathanan-Koerner iteration of :func:`.local_fit.rational_fit`, compiled.

The critical-pole search fits one small window (8 samples, 4 entries, degrees 4/3) per
candidate start and per re-centring: hundreds per noisy scan (measured: 6444 fits in the 4
assessments of ``tests/test_verdicts.py::test_one_percent_undeclared_noise_is_never_
confidently_wrong``). In NumPy a fit took 1.3 ms, nearly all of it the per-call set-up of
``qr``/``lstsq``/``solve`` on 8 x 5 and 32 x 3 matrices; here the same algebra runs in one
compiled call on plain arrays, with the same LAPACK drivers (``geqrf``/``ungqr`` for the QR,
``gelsd`` for the least squares with NumPy's ``rcond``, ``gesv`` for the numerators):
0.14 ms. Checked against the iteration written in NumPy with one least squares for all
unknowns (another algebra): the fitted functions within 3.4e-11 relative on and off 900
windows, exact and at 0.1 % and 1 % noise (``tests/test_critical_pole.py``).

``cache=True``: compiled once per machine into numba's cache (16 s of CPU the first time on
the project's machine; ``apsam assess`` says so when it happens).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def sk_fit(x, values, n1, m, iterations, num_out, den_out):
    """Common-denominator rational fit of ``values`` (k, ne) on ``x`` (k,), complex.

    ``n1`` numerator coefficients per entry (degree ``n1 - 1``), ``m`` denominator
    coefficients ``q_1 .. q_m``, ``iterations`` Sanathanan-Koerner iterations; writes
    ``num_out`` (n1, ne) and ``den_out`` (m,) (:func:`.local_fit.rational_fit`).
    """
    k, ne = values.shape
    powers_n = np.empty((k, n1), dtype=np.complex128)
    powers_m = np.empty((k, m), dtype=np.complex128)
    for i in range(k):
        for j in range(n1):
            powers_n[i, j] = x[i] ** j
        for j in range(m):
            powers_m[i, j] = x[i] ** (j + 1)
    weight = np.ones(k)
    den = np.zeros(m, dtype=np.complex128)
    rcond = np.finfo(np.float64).eps * max(ne * k, m)  # NumPy's rcond=None
    num = np.zeros((n1, ne), dtype=np.complex128)
    wv = np.empty((k, ne), dtype=np.complex128)
    a = np.empty((k, n1), dtype=np.complex128)
    blk = np.empty((k, m), dtype=np.complex128)
    b = np.empty((k, ne), dtype=np.complex128)
    for _ in range(iterations):
        for i in range(k):
            for j in range(n1):
                a[i, j] = powers_n[i, j] * weight[i]
            for e in range(ne):
                wv[i, e] = values[i, e] * weight[i]
        q, r = np.linalg.qr(a)
        q = np.ascontiguousarray(q)
        qh = np.ascontiguousarray(q.conj().T)
        if m:
            # the numerators' unknowns projected out (separable least squares), one block
            # per entry, then the columns equilibrated (powers of x differ in scale)
            mat = np.empty((ne * k, m), dtype=np.complex128)
            for e in range(ne):
                for i in range(k):
                    for j in range(m):
                        blk[i, j] = -wv[i, e] * powers_m[i, j]
                proj = blk - q @ (qh @ blk)
                mat[e * k:(e + 1) * k, :] = proj
            pv = wv - q @ (qh @ wv)
            rhs = np.empty(ne * k, dtype=np.complex128)
            for e in range(ne):
                for i in range(k):
                    rhs[e * k + i] = pv[i, e]
            scale = np.empty(m)
            for j in range(m):
                scale[j] = np.sqrt(np.sum(np.abs(mat[:, j]) ** 2))
                if scale[j] == 0.0:
                    scale[j] = 1.0
                mat[:, j] /= scale[j]
            sol = np.linalg.lstsq(mat, rhs, rcond)[0]
            for j in range(m):
                den[j] = sol[j] / scale[j]
        for i in range(k):
            qv = 1.0 + 0.0j
            for j in range(m):
                qv += powers_m[i, j] * den[j]
            for e in range(ne):
                b[i, e] = wv[i, e] * qv
            weight[i] = 1.0 / max(abs(qv), 1e-12)
        num = np.linalg.solve(r, qh @ b)
    num_out[:, :] = num
    den_out[:] = den
