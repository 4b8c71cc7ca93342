"""Nothing lost: checkpoint, interrupt and resume, retry-once, failure reporting, CLI."""

import dataclasses
import json
from collections import Counter

import numpy as np
import pytest

from apsam.app.cli.dispatch import main
from apsam.formats.native import read_response
from apsam.synthetic.devices import admittance_msd
from emt.devices.toy.model import make_toy, simulate_toy
from sweep import run_sweep, toy_rig
from sweep.checkpoint import load, partial_path
from sweep.plan import explicit_plan

DEV = make_toy()
PLAN = explicit_plan("-200,3,20,61,140,300", 50)
KW = dict(workers=1, mirror=True, multitone=False, adaptive_step=True)
CALLS: list[tuple] = []
STATE = {"stop_after": None, "fail": set(), "fail_once": set()}


def _counting_runner(device, t_end, **kw):
    """simulate_toy that records each real run (warm-up runs of 10 steps are not counted),
    can be interrupted after k runs, and can fail for chosen tone sets."""
    tones = tuple(round(f, 6) for f in kw["tones_hz"])
    if t_end > 100 * kw["dt"]:
        if STATE["stop_after"] is not None and len(CALLS) >= STATE["stop_after"]:
            raise KeyboardInterrupt  # what Ctrl-C does in the middle of a sweep
        CALLS.append(tones)
        if tones in STATE["fail"]:
            raise RuntimeError(f"solver blew up for tones {tones}")
        if tones in STATE["fail_once"]:
            STATE["fail_once"].discard(tones)
            raise RuntimeError("transient failure")
    return simulate_toy(device, t_end, **kw)


RIG = dataclasses.replace(toy_rig(DEV), runner=_counting_runner)


@pytest.fixture(autouse=True)
def _reset():
    CALLS.clear()
    STATE.update(stop_after=None, fail=set(), fail_once=set())
    yield


def test_interrupt_then_resume_equals_uninterrupted(tmp_path):
    ref = run_sweep(RIG, PLAN, **KW)
    # the plan's runs and the error-bar checks' repeats (sweep.uncertainty), each once
    n_runs = ref.meta["runs"]["n_runs"] + ref.meta["uncertainty"]["cost"]["runs"]
    assert len(CALLS) == n_runs
    every = Counter(CALLS)
    CALLS.clear()

    ck = tmp_path / "y.csv.partial.jsonl"
    STATE["stop_after"] = 3
    with pytest.raises(KeyboardInterrupt):
        run_sweep(RIG, PLAN, checkpoint=ck, **KW)
    first = list(CALLS)
    assert len(first) == 3
    # the partial file is valid and holds exactly the finished runs
    header = json.loads(ck.read_text().splitlines()[0])
    assert len(load(ck, header["fingerprint"])) == 3

    STATE["stop_after"] = None
    CALLS.clear()
    res = run_sweep(RIG, PLAN, checkpoint=ck, resume=True, **KW)
    # no finished run was computed twice
    # (a check's half-amplitude repeat has its run's tones: compare as multisets)
    assert len(CALLS) == n_runs - 3 and Counter(CALLS) == every - Counter(first)
    # bit equality: the same deterministic runs in the same process (repr round trip)
    np.testing.assert_array_equal(res.matrix, ref.matrix)
    assert res.meta == ref.meta

    # and the written files are byte for byte the same
    from apsam.formats.native import write_response

    write_response(ref, tmp_path / "a.csv")
    write_response(res, tmp_path / "b.csv")
    # bytes: equal data written twice by the same process
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_truncated_last_line_is_ignored(tmp_path):
    ck = tmp_path / "c.partial.jsonl"
    STATE["stop_after"] = 2
    with pytest.raises(KeyboardInterrupt):
        run_sweep(RIG, PLAN, checkpoint=ck, **KW)
    text = ck.read_text()
    ck.write_text(text + text.splitlines()[-1][:40])  # a record cut short mid-write
    STATE["stop_after"] = None
    CALLS.clear()
    res = run_sweep(RIG, PLAN, checkpoint=ck, resume=True, **KW)
    assert len(res) == len(PLAN)


def test_failed_run_is_retried_once():
    ref = run_sweep(RIG, PLAN, **KW)
    CALLS.clear()
    STATE["fail_once"] = {(3.0,)}
    res = run_sweep(RIG, PLAN, **KW)
    assert CALLS.count((3.0,)) == 2
    np.testing.assert_array_equal(res.matrix, ref.matrix)
    assert res.meta["failed"] == []


def test_failing_run_reported_not_dropped(tmp_path, capsys):
    STATE["fail"] = {(3.0,)}
    with pytest.warns(UserWarning, match="1 of 6 frequencies failed"):
        res = run_sweep(RIG, PLAN, **KW)
    assert CALLS.count((3.0,)) == 2  # tried, retried, then given up
    assert 3.0 not in res.freq_hz and len(res) == len(PLAN) - 1
    (failed,) = res.meta["failed"]
    assert failed["freq_hz"] == "3" and len(failed["errors"]) == 2
    assert "solver blew up" in failed["errors"][0]


def test_cli_toy_sweep_and_outputs(tmp_path, capsys):
    out = tmp_path / "y.npz"
    rc = main(["sweep", "--scenario", "toy", "--freqs", "3,20,140,-300", "--quiet",
               "--out", str(out), "--workers", "1"])
    assert rc == 0
    r = read_response(out)
    y = admittance_msd(DEV.ss, r.freq_hz, DEV.f1_hz)
    # RK4 at <= 200 us and 40 steps per period of the highest tone (see test_sweep_toy)
    assert np.abs(r.matrix - y).max() <= 1e-4 * np.abs(y).max()
    assert r.meta["scenario"] == "toy" and r.meta["amplitude_pu"] == 0.01
    for key in ("settle_s", "plan", "runs", "tricks", "failed", "noise"):
        assert key in r.meta
    assert not partial_path(out).exists()  # removed once the output is complete
    # refuses to overwrite without --force / --resume
    rc = main(["sweep", "--scenario", "toy", "--freqs", "3", "--quiet", "--out", str(out)])
    assert rc == 2 and "exists" in capsys.readouterr().err
    rc = main(["sweep", "--scenario", "toy", "--freqs", "3", "--quiet", "--force",
               "--out", str(out), "--workers", "1"])
    assert rc == 0 and len(read_response(out)) == 1


@pytest.mark.parametrize("argv", [
    ["--freqs", "3,abc"],
    ["--freqs", "50"],
    ["--df", "0"],
    ["--fmin", "0"],
    ["--df", "1", "--freqs", "3"],
    ["--plan", "dense"],
    ["--amplitude", "-1", "--freqs", "3"],
    ["--amplitude", "0.5", "--freqs", "3"],
    ["--workers", "0", "--freqs", "3"],
    ["--noise", "0.01", "--freqs", "3"],
    ["--noise", "-1", "--seed", "1", "--freqs", "3"],
    ["--executor", "dask", "--freqs", "3"],
    ["--executor", "spark", "--freqs", "3"],
    ["--scheduler", "tcp://127.0.0.1:8786", "--freqs", "3"],
    ["--set", "toy.nope=1", "--freqs", "3"],
    ["--set", "toy.kp_d=abc", "--freqs", "3"],
    ["--resume", "--freqs", "3"],
])
def test_cli_bad_input_exit_2(tmp_path, capsys, argv):
    try:
        rc = main(["sweep", "--scenario", "toy", "--quiet", "--out",
                   str(tmp_path / "y.csv"), *argv])
    except SystemExit as exc:  # argparse's own errors exit 2 with one line
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err


def test_cli_bad_out_exit_2(tmp_path, capsys):
    for out in (tmp_path / "y.txt", tmp_path / "missing" / "y.csv"):
        rc = main(["sweep", "--scenario", "toy", "--freqs", "3", "--out", str(out)])
        assert rc == 2
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("spec", ["-733,12,61", "-120:-80:20,7", "-1e2"])
def test_cli_freqs_with_leading_minus_as_typed(tmp_path, spec):
    # issue 18: the spec is the next word, as users type it (no --freqs=SPEC needed)
    out = tmp_path / "y.csv"
    rc = main(["sweep", "--scenario", "toy", "--freqs", spec, "--no-multitone", "--quiet",
               "--out", str(out)])
    assert rc == 0
    want = sorted(float(f) for f in explicit_plan(spec, 50).freqs)
    np.testing.assert_array_equal(read_response(out).freq_hz, want)
