"""Accuracy and speed of the ringdown fitters (matrix pencil vs Prony) on seeded trials.

Signal: 2 s at 500 Hz (1000 samples), real, DC 2.0 plus three damped cosines
(sigma, f, amplitude) = (-0.23 1/s, 5 Hz, 1.0), (-3 1/s, 345/(2 pi) Hz, 0.5),
(-40 1/s, 120 Hz, 0.8), white Gaussian noise at the stated SNR (against the AC power).
For each method and SNR the table gives, over the seeded trials, the RMS error of sigma (1/s)
and f (Hz) of the first two modes, their single-mode Cramer-Rao bound (closed form, computed
here independently of emt.modal), the RMS of error / reported std, and the failure count
(no mode found within 1 Hz). Timing: mean wall time per fit, and a plain SVD of the same
Hankel matrix as baseline.

With ``--emt`` it also fits EMT ringdowns of the DFIG model (scenario paper-sim, 5 % voltage
dip 0.10-0.15 s, window from 0.2 s) and compares the dominant dq-frame mode with the
rightmost oscillatory eigenvalue of the linearised model (emt.closed_loop_eigen).

Run: ``OPENBLAS_NUM_THREADS=1 python3 benchmarks/bench_modal.py [trials] [--emt]``.
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np
import scipy.linalg

from emt import modal

FS_HZ = 500.0
DURATION_S = 2.0
DC = 2.0
MODES = ((-0.23, 5.0, 1.0), (-3.0, 345.0 / (2.0 * np.pi), 0.5), (-40.0, 120.0, 0.8))


def clean_signal(t: np.ndarray) -> np.ndarray:
    """DC plus the damped cosines of ``MODES`` at times ``t`` (s)."""
    return DC + sum(a * np.exp(s * t) * np.cos(2 * np.pi * f * t + 0.3) for s, f, a in MODES)


def crb_sigma(t: np.ndarray, sigma: float, amp_half: float, noise_var: float) -> float:
    """Single-mode CRB std of sigma (= of omega), 1/s: var = N0 / (2|a|^2 (S2 - S1^2/S0))."""
    w = np.exp(2.0 * sigma * t)
    s0, s1, s2 = w.sum(), (t * w).sum(), (t * t * w).sum()
    return float(np.sqrt(noise_var / (2.0 * amp_half**2 * (s2 - s1 * s1 / s0))))


def main(trials: int = 30) -> None:
    t = np.arange(int(FS_HZ * DURATION_S)) / FS_HZ
    x = clean_signal(t)
    p_ac = np.mean((x - DC) ** 2)
    fitters = {
        "pencil (auto order)": lambda y: modal.matrix_pencil(y, 1 / FS_HZ),
        "prony (auto order)": lambda y: modal.prony(y, 1 / FS_HZ),
        "pencil (order 30)": lambda y: modal.matrix_pencil(y, 1 / FS_HZ, order=30),
        "prony (order 30)": lambda y: modal.prony(y, 1 / FS_HZ, order=30),
    }
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, python {platform.python_version()}"
    )
    print(f"OPENBLAS_NUM_THREADS={threads} (on a loaded machine 1 is ~10x faster for these SVDs)")
    print(f"{trials} trials, N = {t.size}, fs = {FS_HZ} Hz")
    head = "method               SNR  mode  rms dsig   CRB sig  rms df_Hz  CRB f_Hz  z_rms  fails"
    print(head)
    for snr_db in (40.0, 20.0):
        noise_var = p_ac / 10 ** (snr_db / 10)
        for name, fit_fn in fitters.items():
            errs = {0: [], 1: []}
            fails = {0: 0, 1: 0}
            for seed in range(trials):
                rng = np.random.default_rng(seed)
                fit = fit_fn(x + rng.standard_normal(t.size) * np.sqrt(noise_var))
                for i in (0, 1):
                    near = [m for m in fit.modes if abs(m.freq_hz - MODES[i][1]) < 1.0]
                    if not near:
                        fails[i] += 1
                        continue
                    m = max(near, key=lambda m: m.energy)
                    errs[i].append(
                        (m.sigma - MODES[i][0], m.freq_hz - MODES[i][1], m.sigma_std, m.freq_std_hz)
                    )
            for i in (0, 1):
                crb = crb_sigma(t, MODES[i][0], MODES[i][2] / 2, noise_var)
                e = np.array(errs[i]) if errs[i] else np.full((1, 4), np.nan)
                z = np.concatenate([e[:, 0] / e[:, 2], e[:, 1] / e[:, 3]])
                print(
                    f"{name:20s} {snr_db:3.0f}  {MODES[i][1]:5.1f} "
                    f"{np.sqrt(np.mean(e[:, 0] ** 2)):9.2e} {crb:9.2e} "
                    f"{np.sqrt(np.mean(e[:, 1] ** 2)):10.2e} {crb / (2 * np.pi):9.2e} "
                    f"{np.sqrt(np.mean(z**2)):6.2f} {fails[i]:5d}"
                )
    rng = np.random.default_rng(0)
    y = x + rng.standard_normal(t.size) * np.sqrt(p_ac / 1e4)
    hank = scipy.linalg.hankel(y[: t.size - t.size // 3], y[t.size - t.size // 3 - 1 :])
    for label, fn in (
        ("baseline SVD of the Hankel", lambda: scipy.linalg.svd(hank, full_matrices=False)),
        ("matrix_pencil", lambda: modal.matrix_pencil(y, 1 / FS_HZ)),
        ("prony", lambda: modal.prony(y, 1 / FS_HZ)),
    ):
        t_start = time.perf_counter()
        for _ in range(10):
            fn()
        print(f"{label:28s} {(time.perf_counter() - t_start) / 10 * 1e3:8.1f} ms per call")


def emt_check() -> None:
    """Ringdown fits of EMT phase currents against the linearised model's eigenvalues."""
    import emt

    print("EMT ringdown vs eigenvalue (dq frame): Krp, frame, sigma_fit, sigma_eig, f_fit, f_eig")
    for krp, t_end in ((0.15, 2.2), (0.1, 1.5)):
        sc = emt.load_scenario("paper-sim", [f"rsc.kp_d={krp}", f"rsc.kp_q={krp}"])
        eig = emt.closed_loop_eigen(sc).eigenvalues
        osc = eig[eig.imag > 2 * np.pi]
        lam = osc[np.argmax(osc.real)]
        f1 = sc.params.machine.f_rated_hz
        run = emt.simulate(sc, t_end, events=[emt.VoltageDip(0.05, 0.1, 0.15)])
        abc = np.stack([run.channels[k] for k in ("i_a", "i_b", "i_c")], axis=1)
        t, abc = modal.select_window(run.t, abc, 0.2, t_end)
        dt = t[1] - t[0]
        t_start = time.perf_counter()
        x_dq = modal.to_synchronous(abc, f1, t)
        y, dt_d, delay = modal.decimate(x_dq, dt, modal.decimation_factor(dt, 20.0))
        fit = modal.matrix_pencil(y, dt_d, t0=t[0] + delay)
        elapsed = time.perf_counter() - t_start
        m = modal.critical_mode(fit, band_hz=(1.0, 20.0), min_share=0.05)
        print(
            f"{krp:5.2f} dq      {m.sigma:+.5f} {lam.real:+.5f} {m.freq_hz:8.5f} "
            f"{lam.imag / (2 * np.pi):8.5f}  (fit {elapsed * 1e3:.0f} ms, N={fit.n_samples}, "
            f"order {fit.order}, residual {fit.residual:.1e})"
        )
        y, dt_d, delay = modal.decimate(abc[:, 0], dt, modal.decimation_factor(dt, 120.0))
        fit = modal.matrix_pencil(y, dt_d, t0=t[0] + delay)
        for sign in (1, -1):
            f_true = f1 + sign * lam.imag / (2 * np.pi)
            m = max((m for m in fit.modes if abs(m.freq_hz - f_true) < 0.5), key=lambda m: m.energy)
            print(
                f"{krp:5.2f} phase a {m.sigma:+.5f} {lam.real:+.5f} {m.freq_hz:8.5f} {f_true:8.5f}"
            )


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--emt"]
    main(int(args[0]) if args else 30)
    if "--emt" in sys.argv:
        emt_check()
