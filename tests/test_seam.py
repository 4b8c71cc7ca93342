"""Every device behind the seam keeps its side of the contract (emt/seam.py): the protocol's
methods, a built-in scenario naming it, sane rig numbers, a solvable operating point and a
finite 2-in 2-out terminal model. New devices are found without a registry edit. (That a
device's time-domain rig reproduces its terminal model is each device's own test:
tests/test_sweep_toy.py, tests/test_sweep_emt.py, tests/test_vsc2l.py.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

import emt
from emt import seam

KINDS = sorted(seam.device_modules())
METHODS = ("rig_info", "operating_point", "run_terminal", "simulate", "terminal_state_space",
           "closed_loop", "network")


def test_devices_are_discovered():
    assert {"dfig", "toy", "vsc-2l"} <= set(KINDS)
    for kind, module in seam.device_modules().items():  # the lookup's naming rule holds
        assert module == "emt.devices." + kind.replace("-", ""), (kind, module)
    with pytest.raises(emt.InputError, match="unknown device"):
        seam.device("no-such-device")


@pytest.mark.parametrize("kind", KINDS)
def test_protocol_and_a_scenario(kind):
    dev = seam.device(kind)
    assert dev.kind == kind and isinstance(dev.description, str) and dev.description
    for name in METHODS:
        assert callable(getattr(dev, name)), name
    scenarios = [s for s in emt.list_scenarios() if emt.load_scenario(s).kind == kind]
    assert scenarios, f"no built-in scenario of device {kind!r}"


@pytest.mark.parametrize("kind", KINDS)
def test_rig_info_and_terminal_model(kind):
    name = next(s for s in emt.list_scenarios() if emt.load_scenario(s).kind == kind)
    sc = emt.load_scenario(name)
    info = emt.rig_info(sc)
    assert info.f1_hz > 0 and info.v_base_v > 0
    assert 0 < info.dt_s <= info.dt_max_s and info.settle_s > 0
    op = emt.operating_point(sc)
    assert math.isfinite(abs(op.v_terminal)) and abs(op.v_terminal) > 0
    ss = emt.device_state_space(sc, op)
    assert ss.b.shape[1] == 2 and ss.c.shape[0] == 2 and ss.d.shape == (2, 2)
    y = ss.transfer(np.array([2j * math.pi * 3.0]))
    assert y.shape == (1, 2, 2) and np.isfinite(y).all()
