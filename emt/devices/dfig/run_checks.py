"""The checks a run carries across its chunks (:func:`.simulation.simulate_stream`): the
DC-link energy balance ``0.5 C (V_dc(t)^2 - V_dc(0)^2) = int (P_gsc - P_rsc) dt`` and the
converters' run-time extremes (:func:`.ratings.run_extremes`), and the warnings they give."""

from __future__ import annotations

import numpy as np

from . import model as m
from .ratings import merge_extremes, run_extremes, run_warnings

#: Relative tolerance of the DC energy balance: trapezoidal integration of the decimated
#: power (step <= 250 us) of signals whose fastest components are <= 1 kHz is accurate to
#: well below 1e-3 of the energy exchanged.
ENERGY_RTOL = 1e-3


def dc_energy_error(t, x, aux, c_f) -> float:
    """Relative DC-link energy-balance error of a run (see the module docstring)."""
    if t.size < 2:
        return 0.0
    e = 0.5 * c_f * (x[:, m.X_VDC] ** 2 - x[0, m.X_VDC] ** 2)
    pw = aux[:, m.A_P_GSC] - aux[:, m.A_P_RSC]
    dt = np.diff(t)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * dt * (pw[1:] + pw[:-1]))])
    scale = np.concatenate([[0.0], np.cumsum(0.5 * dt * (np.abs(aux[1:, m.A_P_GSC])
                                                          + np.abs(aux[:-1, m.A_P_GSC])))])
    scale = max(float(scale[-1]), 1e-300)
    return float(np.max(np.abs(e - integral)) / scale)


class _EnergyBalance:
    """:func:`dc_energy_error` accumulated over consecutive blocks of rows."""

    def __init__(self, c_f: float):
        self.c_f = c_f
        self.v0 = None
        self.last = None        # (t, p_gsc - p_rsc, |p_gsc|) of the previous block's end
        self.integral = 0.0
        self.scale = 0.0
        self.dev = 0.0

    def update(self, t, v_dc, p_gsc, p_rsc) -> None:
        if t.size == 0:
            return
        pw = p_gsc - p_rsc
        pa = np.abs(p_gsc)
        if self.v0 is None:
            self.v0 = float(v_dc[0])
        else:
            t = np.concatenate([[self.last[0]], t])
            pw = np.concatenate([[self.last[1]], pw])
            pa = np.concatenate([[self.last[2]], pa])

        dt = np.diff(t)
        integral = self.integral + np.concatenate(
            [[0.0], np.cumsum(0.5 * dt * (pw[1:] + pw[:-1]))])
        scale = self.scale + float(np.sum(0.5 * dt * (pa[1:] + pa[:-1])))
        e = 0.5 * self.c_f * (v_dc ** 2 - self.v0 ** 2)
        off = integral.size - v_dc.size   # 1 when a carried row leads the block
        if e.size:
            self.dev = max(self.dev, float(np.max(np.abs(e - integral[off:]))))
        self.integral = float(integral[-1])
        self.scale = scale
        self.last = (float(t[-1]), float(pw[-1]), float(pa[-1]))

    def error(self) -> float:
        if self.last is None or (self.scale == 0.0 and self.dev == 0.0):
            return 0.0
        return self.dev / max(self.scale, 1e-300)


class RunChecks:
    """Energy balance and extremes of a run, block by block of kernel rows."""

    def __init__(self, c_f: float):
        self.energy = _EnergyBalance(c_f)
        self.extremes = None

    def update(self, t, xs, aux) -> None:
        """Add a block of rows: times (s), states and aux values of the kernel."""
        self.energy.update(t, xs[:, m.X_VDC], aux[:, m.A_P_GSC], aux[:, m.A_P_RSC])
        self.extremes = merge_extremes(self.extremes, run_extremes(xs, aux))

    def finish(self, bad_name: str | None, t_stop: float) -> tuple[float, dict, list[str]]:
        """``(dc_energy_error, extremes, warnings)`` of the whole run, which stopped at
        ``t_stop`` (s), diverged in state ``bad_name`` unless None."""
        notes = []
        if bad_name is not None:
            notes.append(f"diverged: the run stopped at t = {t_stop:.6g} s: state {bad_name} "
                         "is non-finite or past its bound")
        err = self.energy.error()
        if bad_name is None and err > ENERGY_RTOL:
            notes.append(f"dc_energy_balance: off by {err:.2g} (relative)")
        if self.extremes is not None:
            notes.extend(run_warnings(self.extremes))
        return err, self.extremes or {}, notes
