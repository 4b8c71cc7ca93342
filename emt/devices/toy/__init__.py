"""The sweep tests' exact device: a linear dq-frame R-L branch with a PI current controller
(different d and q gains) and a filtered voltage feed-forward (:mod:`.model`), behind the
same seam as the DFIG. Scenario ``toy`` (``emt/scenarios/toy.toml``), overrides
``toy.field=value``. It has no network: grid-connected runs and closed loops are refused.
"""

from __future__ import annotations

from typing import ClassVar

from emt.errors import InputError
from emt.seam import RigInfo

from .model import ToyScenarioParams

#: CPU s per step of the toy (one tone) and per further tone: 0.5 us and 0.11 us, measured
#: (min of 5 runs of 0.5 s at 20 us, 1 and 20 tones) on the project's 2-core machine.
STEP_CPU_S = 5e-7
TONE_CPU_S = 1.1e-7


class ToyDeviceModel:
    """The toy behind the device seam (:class:`emt.seam.Device`)."""

    kind = "toy"
    description = "linear R-L + PI current control test device with an exact admittance"
    params_type = ToyScenarioParams
    aliases: ClassVar[dict] = {}

    def rig_info(self, params: ToyScenarioParams) -> RigInfo:
        p = params.toy
        return RigInfo(f1_hz=p.f1_hz, v_base_v=p.v_rated_v, dt_s=p.dt_s, dt_max_s=p.dt_max_s,
                       settle_s=p.settle_s, step_cpu_s=STEP_CPU_S, tone_cpu_s=TONE_CPU_S)

    def operating_point(self, params: ToyScenarioParams):
        from .model import make_toy

        return make_toy(params.toy)

    def run_terminal(self, params: ToyScenarioParams, t_end, *, op=None, **kwargs):
        from .model import simulate_toy

        return simulate_toy(params, t_end, op=op, **kwargs)

    def terminal_state_space(self, params: ToyScenarioParams, op=None):
        from .model import toy_state_space

        return toy_state_space(params.toy)

    def _no_grid(self, *args, **kwargs):
        raise InputError("the toy device has no network: it runs only in the sweep rig")

    simulate = closed_loop = network = _no_grid


DEVICE = ToyDeviceModel()
