"""Acceptance statistics of the APSAM criterion on exact synthetic cases (not a test).

For seeds ``0 .. N-1``: ``random_device(damping=(0.3, 0.6))`` tuned by ``place_critical_zero``
to sigma = +0.3, +0.05, -0.05, -0.15 1/s, on a series R-L grid (0.05 ohm, 1 mH) and an R-L-C
grid (C = 2 mF); sweeps at 0.5, 1, 2 Hz over (-1000, 1000) Hz and a seed-like plan (1 Hz in
(0, 100) Hz, 10 Hz elsewhere), f1 (and with C 0 Hz and 2 f1) left out; 1 Hz with 0.1 % and
1 % relative complex noise on Y, declared (``noise_rel``) or not. Truth: exact zeros of D with
real part > 0. "domain" = the critical zero is > 5 Hz (2 pi 5 rad/s) from every device pole
and capacitor pole and > 3 Hz from f1. Prints right / unresolved / unresolved-and-wrong /
WRONG (confident and wrong) per plan.

Run: ``python benchmarks/acceptance_apsam_synthetic.py [N]`` (N = 15 takes ~10 min on one
core).
"""

from __future__ import annotations

import sys
import warnings
from collections import Counter

import numpy as np

from apsam import synthetic as sy
from apsam.assess import assess
from apsam.grid import SeriesRLC
from apsam.response import FrequencyResponse

F1, R, L = 50.0, 0.05, 1e-3


def outcome(a, truth):
    if a.resolved:
        return "right" if a.rhp_zeros == truth else "WRONG"
    return "unresolved" if a.rhp_zeros == truth else "unresolved_wrong"


def main(n_seeds: int = 15) -> int:
    warnings.simplefilter("ignore")
    tally: dict[tuple, Counter] = {}
    for seed in range(n_seeds):
        dev0 = sy.random_device(np.random.default_rng(seed), damping=(0.3, 0.6))
        for c_f in (None, 2e-3):
            grid = SeriesRLC(R, L, c_f)
            for sigma in (0.3, 0.05, -0.05, -0.15):
                try:
                    dev, z0 = sy.place_critical_zero(dev0, F1, R, L, c_f, sigma)
                except ValueError:
                    continue
                zeros = sy.closed_loop_zeros_msd(dev, F1, R, L, c_f)
                truth = int(np.sum(zeros.real > 0))
                sing = dev.poles_dq() + 2j * np.pi * F1
                if c_f is not None:
                    sing = np.concatenate([sing, [0.0, 4j * np.pi * F1]])
                crit = zeros[np.abs(zeros.real) < 1.0]
                sep = min(np.min(np.abs(sing - z)) for z in crit)
                dom = sep > 2 * np.pi * 5 and abs(z0.imag / (2 * np.pi) - F1) > 3
                key = "domain" if dom else "outside"
                for kind in (0.5, 1.0, 2.0, "seed"):
                    f = sy.sweep_frequencies(kind, F1, c_f)
                    a = assess(sy.admittance_response(dev, f, F1), grid)
                    tally.setdefault((key, kind), Counter())[outcome(a, truth)] += 1
                f = sy.sweep_frequencies(1.0, F1, c_f)
                y = sy.admittance_msd(dev, f, F1)
                rng = np.random.default_rng(100 + seed)
                for rel in (1e-3, 1e-2):
                    eps = rng.standard_normal(y.shape) + 1j * rng.standard_normal(y.shape)
                    noisy = FrequencyResponse(f, y * (1 + rel * eps / np.sqrt(2)), F1)
                    for declared in (0.0, rel):
                        a = assess(noisy, grid, noise_rel=declared)
                        tally.setdefault(("all", f"1 Hz noise {rel:g}, declared {declared:g}"),
                                         Counter())[outcome(a, truth)] += 1
    for (key, kind), c in sorted(tally.items(), key=str):
        print(f"{key:8s} {kind!s:30s} " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 15))
