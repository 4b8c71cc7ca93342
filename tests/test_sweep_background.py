"""A distorted grid (the scenario's ``[background]`` table) and the zero-injection baseline.

Independent reference: the toy's exact admittance (``admittance_msd``). The toy is linear,
so superposition makes the baseline subtraction exact up to rounding: the distorted sweep
must come back to the clean sweep's accuracy (bound: 2x the clean error plus 1e-9 of
||Y||, the float floor of differencing spectra 20x larger than the response's); without
the baseline the background's response at the tone bins (and the interharmonic's leakage)
is an error of order the background over the injection, which must be seen.
"""

import numpy as np
import pytest

from apsam.synthetic.devices import admittance_msd
from emt.devices.toy.model import make_toy
from emt.errors import InputError
from emt.scenario import load_scenario
from sweep import run_sweep, scenario_rig
from sweep.plan import explicit_plan

TOML = """
[scenario]
name = "toy-distorted"
device = "toy"
[toy]
[background]
harmonics = [[5, 0.01, 0.0], [7, 0.01, 30.0]]
tones = [[87.5, 0.01, 60.0]]
"""
PLAN = explicit_plan("-250,-37,3,20,61,140,350", 50)


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("bg") / "toy-distorted.toml"
    path.write_text(TOML)
    return path


def _err(resp):
    dev = make_toy()
    y = admittance_msd(dev.ss, resp.freq_hz, dev.f1_hz)
    return np.abs(resp.matrix - y).max(axis=(1, 2)) / np.linalg.norm(y, 2, axis=(1, 2))


def test_background_table_parsed_with_the_sequence_of_each_order(scenario_file):
    sc = load_scenario(str(scenario_file))
    # 5th negative sequence (-250 Hz), 7th positive (+350 Hz), the interharmonic as given
    assert sc.background == ((-250.0, 0.01, 0.0), (350.0, 0.01, 30.0), (87.5, 0.01, 60.0))
    assert load_scenario("toy").background == ()


@pytest.mark.parametrize("bad, match", [
    ("harmonics = [[3, 0.01, 0.0]]", "zero sequence"),
    ("tones = [[87.5, 0.5, 0.0]]", "not in"),
    ("tones = [[87.5, 0.01]]", "must be"),
    ("levels = []", "unknown key"),
])
def test_background_table_errors(tmp_path, bad, match):
    path = tmp_path / "bad.toml"
    path.write_text('[scenario]\ndevice = "toy"\n[toy]\n[background]\n' + bad + "\n")
    with pytest.raises(InputError, match=match):
        load_scenario(str(path))


def test_baseline_subtraction_restores_clean_accuracy(scenario_file):
    clean = run_sweep(scenario_rig("toy"), PLAN, workers=1, checks="none")
    rig = scenario_rig(str(scenario_file))
    assert len(rig.background) == 3 and rig.meta["background"]
    with pytest.warns(UserWarning, match="background is not small"):
        fixed = run_sweep(rig, PLAN, workers=1, checks="none")
    raw = run_sweep(rig, PLAN, workers=1, checks="none", baseline=False)
    e_clean, e_fixed, e_raw = _err(clean), _err(fixed), _err(raw)
    assert e_fixed.max() <= 2 * e_clean.max() + 1e-9, (e_fixed.max(), e_clean.max())
    assert e_raw.max() > 1e-2  # the uncorrected error is real (and reported)
    bg = fixed.meta["background"]
    assert bg["subtracted"] and bg["baseline_runs"] >= 1 and bg["n_large"] >= 1
    assert not raw.meta["background"]["subtracted"]


def test_split_groups_keeps_avoided_offsets_apart():
    from sweep.tone_groups import split_groups

    assert split_groups([[1, 2, 3, 4]], {3}) == [[1, 3], [2, 4]]
    rng = np.random.default_rng(0)
    group = sorted(set(rng.integers(1, 400, 60).tolist()))
    avoid = {87, 174, 300}
    out = split_groups([group], avoid)
    assert sorted(d for g in out for d in g) == group  # nothing lost, nothing added
    for g in out:
        assert all(abs(a - b) not in avoid and a + b not in avoid
                   for i, a in enumerate(g) for b in g[i + 1:])
