"""The averaged DFIG (machine, rotor- and grid-side converters with their controls, DC
link, PLL) on a transformer + line with an optional series capacitor: the seed's system.

``DEVICE`` implements :class:`emt.seam.Device`. Importing this package loads no numba: the
kernels are imported by the methods that need them.

Modules: :mod:`.params` (parameter groups, seed tab_2/tab_3 defaults), :mod:`.model`
(jitted right-hand side, packed-array layout), :mod:`.kernel` (RK4 loops),
:mod:`.packing` (parameters -> packed arrays), :mod:`.equilibrium` (operating point),
:mod:`.op_cache` (solved points kept on disk), :mod:`.linear` (linearisation),
:mod:`.simulation` (runs), :mod:`.run_checks` (energy balance, extremes), :mod:`.channels`
(output channels), :mod:`.events` (the event table), :mod:`.ratings` (converter limits),
:mod:`.wind` (wind-speed operating points).
"""

from __future__ import annotations

from emt.network import SeriesBranch
from emt.seam import RigInfo

from .params import ALIASES, Params

# Settling time of a sweep's run before the FFT window: ``solver.settle_s`` of the scenario
# (default 1.5 s). Measured on paper-sim, Krp = 0.15, against the linearised admittance:
# 0.5 s leaves 1.6e-3 of ||Y|| near f1 (injection transient of the slow loops), 1.0 s below
# 1e-3, 1.5 s 7e-5 (then the 1 % amplitude's nonlinearity dominates). Multitone runs need the
# 1.5 s: their transients add up. A scenario with a slower device mode sets more
# (paper-sim-calibrated: 4 s for its -2.35 1/s DC-link mode).
#: Largest RK4 step of the kernels, s (their documented limit). On the paper scenarios the
#: seed-plan error did not change between 20 and 50 us (it is set by the settling transient
#: and the tones' nonlinearity, see solver.settle_s).
DT_MAX_S = 50e-6
#: CPU s per step with one tone, and per further tone (rotating-phasor tones): 0.28 us and
#: 3 ns, measured on the project's 2-core machine.
STEP_CPU_S = 2.8e-7
TONE_CPU_S = 3e-9


class DfigDevice:
    """The DFIG behind the device seam (:class:`emt.seam.Device`)."""

    kind = "dfig"
    description = "averaged DFIG (RSC, GSC, DC link, PLL) on a series R-L(-C) network"
    params_type = Params
    aliases = ALIASES

    def rig_info(self, params: Params) -> RigInfo:
        from .packing import bases

        dt = float(params.solver.dt_s)
        b = bases(params)
        return RigInfo(f1_hz=float(params.machine.f_rated_hz), v_base_v=b.v_peak,
                       dt_s=dt, dt_max_s=max(dt, DT_MAX_S), settle_s=float(params.solver.settle_s),
                       step_cpu_s=STEP_CPU_S, tone_cpu_s=TONE_CPU_S, i_base_a=b.i_peak)

    def operating_point(self, params: Params):
        from .equilibrium import operating_point

        return operating_point(params)

    def run_terminal(self, params: Params, t_end, **kwargs):
        from .simulation import simulate_device

        return simulate_device(params, t_end, **kwargs)

    def simulate(self, params: Params, t_end, **kwargs):
        from .simulation import simulate

        return simulate(params, t_end, **kwargs)

    def terminal_state_space(self, params: Params, op=None):
        from .linear import device_state_space

        return device_state_space(params, op)

    def closed_loop(self, params: Params, op=None):
        from .linear import grid_state_matrix

        return grid_state_matrix(params, op)

    def operating_checks(self, params: Params, op=None):
        from .ratings import operating_checks

        return operating_checks(params, op)

    def network(self, params: Params) -> SeriesBranch:
        from .packing import network_rlc

        r, ell, c = network_rlc(params)
        return SeriesBranch(r_ohm=r, l_h=ell, c_f=c if c > 0 else None)


DEVICE = DfigDevice()
