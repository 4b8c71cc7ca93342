"""One command line: every option of every ``apsam`` subcommand has a help text that shows
its default, the overrides are spelled ``K=V`` everywhere, ``--scenario`` names every
built-in scenario, every command that writes an output has ``--force``, and the wording is
the device's, not the DFIG's, where any device can be meant.

The parsers are walked as argparse builds them (no subcommand is run), so an option added
later without help or default fails here.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from apsam.app.cli.dispatch import SUBCOMMANDS, build_parser, main

#: Actions that take no value: their default (off) goes without saying.
FLAG_ACTIONS = (argparse._StoreTrueAction, argparse._StoreFalseAction,
                argparse._StoreConstAction, argparse._CountAction, argparse._HelpAction,
                argparse._VersionAction)
#: Options whose value is where a command writes.
OUTPUT_OPTIONS = ("--out", "--plot")


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


SUBPARSERS = _subparsers()


def test_every_subcommand_is_walked():
    names = {n for names in SUBCOMMANDS.values() for n in names}
    assert set(SUBPARSERS) == names


def _options(parser):
    return [a for a in parser._actions if a.option_strings]


@pytest.mark.parametrize("name", sorted(SUBPARSERS))
def test_every_option_has_help_showing_its_default(name):
    parser = SUBPARSERS[name]
    formatter = parser._get_formatter()
    missing = []
    for action in _options(parser):
        opt = "/".join(action.option_strings)
        if not action.help or action.help is argparse.SUPPRESS:
            missing.append(f"{opt}: no help")
            continue
        shown = formatter._expand_help(action)  # the text --help prints
        if isinstance(action, FLAG_ACTIONS) or action.required:
            continue
        if "default" not in shown:
            missing.append(f"{opt}: help does not show the default ({shown!r})")
    assert not missing, f"apsam {name}: " + "; ".join(missing)


def test_the_rule_catches_an_option_without_a_default():
    """The check above fails on an option whose help hides a default of None."""
    parser = argparse.ArgumentParser(formatter_class=SUBPARSERS["sweep"].formatter_class)
    action = parser.add_argument("--x", default=None, help="some option")
    assert "default" not in parser._get_formatter()._expand_help(action)
    with_value = parser.add_argument("--y", default=3, help="some option")
    assert "(default: 3)" in parser._get_formatter()._expand_help(with_value)


@pytest.mark.parametrize("name", sorted(SUBPARSERS))
def test_overrides_are_spelled_k_eq_v(name):
    for action in _options(SUBPARSERS[name]):
        if "--set" in action.option_strings:
            assert action.metavar == "K=V", f"apsam {name} --set shows {action.metavar!r}"
        metavar = str(action.metavar or "").strip("'")
        # --vary NAME=LO:HI names a grid term, assess-network's --device NAME=FILE a port:
        # neither is an override
        if "=" in metavar and action.dest not in ("vary", "device"):
            assert metavar.split("=")[0] == "K", (name, action.metavar)


def test_scenario_help_lists_every_builtin():
    from emt.scenario import builtin_scenarios

    names = builtin_scenarios()
    assert len(names) >= 5
    for name, parser in SUBPARSERS.items():
        for action in _options(parser):
            if "--scenario" in action.option_strings:
                for scenario in names:
                    assert scenario in action.help, f"apsam {name} --scenario: {scenario}"


@pytest.mark.parametrize("name", sorted(SUBPARSERS))
def test_every_output_can_be_forced(name):
    opts = {o for a in _options(SUBPARSERS[name]) for o in a.option_strings}
    if opts & set(OUTPUT_OPTIONS) or name == "convert":
        assert "--force" in opts, f"apsam {name} writes outputs but has no --force"


def test_device_neutral_wording():
    for name in ("sweep", "study", "validate"):
        parser = SUBPARSERS[name]
        text = " ".join([parser.description or ""] + [a.help or "" for a in parser._actions])
        assert "DFIG alone" not in text and "Y_DFIG" not in text, name


def test_version():
    out = subprocess.run([sys.executable, "-m", "apsam.app.cli", "--version"],
                         capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("apsam "), out
    assert out.stdout.split()[1][0].isdigit()


def test_one_name_for_a_dip():
    """``simulate`` and ``validate`` both take ``--dip DEPTH@T0:T1``."""
    for name in ("simulate", "validate"):
        action = next(a for a in _options(SUBPARSERS[name]) if "--dip" in a.option_strings)
        assert action.metavar == "DEPTH@T0:T1"


def test_strict_without_scenario_is_rejected(capsys):
    assert main(["assess", "example", "--strict"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--strict needs --scenario" in err[0]


def _one_error_line(capsys) -> str:
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1, err
    return err[0]


def test_convert_takes_the_example_as_assess_does(tmp_path, capsys):
    out = tmp_path / "scan.csv"
    assert main(["convert", "example", str(out)]) == 0
    from apsam.app.cli.assess import example_path
    from apsam.formats.native import read_response

    a, b = read_response(out), read_response(example_path())
    assert len(a) == len(b) and abs(a.freq_hz - b.freq_hz).max() == 0.0


def test_event_after_the_end_is_rejected(capsys):
    assert main(["simulate", "--scenario", "paper-sim", "--event", "rsc.kp=0.1@2"]) == 2
    line = _one_error_line(capsys)
    assert "rsc.kp=0.1@2" in line and "--t-end 1" in line
    assert main(["simulate", "--scenario", "paper-sim", "--t-end", "0.5",
                 "--dip", "0.1@0.5:0.6"]) == 2
    assert "--dip 0.1@0.5:0.6" in _one_error_line(capsys)


def test_gain_step_at_equilibrium_is_said_to_excite_nothing(capsys):
    """A gain step from the exact equilibrium leaves every waveform flat: simulate says so in
    one line (and not when a dip excites the modes, nor for a step that moves the
    equilibrium)."""
    base = ["simulate", "--scenario", "paper-sim", "--set", "rsc.kp=0.2", "--t-end", "0.04"]
    assert main([*base, "--event", "rsc.kp=0.1@0.02", "--json"]) == 0
    err = capsys.readouterr().err
    flat = [line for line in err.splitlines() if "excited" in line]
    assert len(flat) == 1 and "--dip 0.02@0.02:0.03" in flat[0]
    assert main([*base, "--event", "rsc.kp=0.1@0.02", "--dip", "0.02@0.02:0.03",
                 "--json"]) == 0
    assert "excited" not in capsys.readouterr().err
    assert main([*base, "--event", "grid.cs=800e-6@0.02", "--json"]) == 0
    assert "excited" not in capsys.readouterr().err


def test_infeasible_operating_point_names_its_cause(capsys):
    assert main(["linearize", "--scenario", "paper-sim", "--set", "operating.p_pu=100"]) == 2
    line = _one_error_line(capsys)
    assert "operating.p_pu = 100" in line and "rc_ohm" not in line


def test_first_compilation_is_announced(tmp_path):
    """With an empty numba cache (its own directory) both DFIG kernels are to be compiled
    and the note says so; with the checkout's cache as the suite leaves it, nothing."""
    code = ("from apsam.app.cli.common import kernels_to_compile, note_first_compile; "
            "print([n for n, _ in kernels_to_compile('dfig', ['grid', 'device'])]); "
            "note_first_compile('sweep', 'dfig', ['device'])")
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "['run_grid', 'run_device']"
    note = out.stderr.strip().splitlines()
    assert len(note) == 1 and "compiling the DFIG kernels once" in note[0]


def test_study_refuses_a_finished_study_without_force(tmp_path, capsys):
    (tmp_path / "study.csv").write_text("index\n")
    argv = ["study", "--scenario", "paper-sim", "--grid-param", "rsc.kp=0.15",
            "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "--force" in _one_error_line(capsys)
    assert main([*argv, "--force", "--resume"]) == 2
    _one_error_line(capsys)
    assert (tmp_path / "study.csv").exists()  # nothing removed by a refused command


def test_validate_says_when_the_fit_is_another_mode():
    """The check against the linearised model's own eigenvalues: a fit equal to the second
    oscillatory mode is flagged, a fit equal to the compared (rightmost) one is not."""
    from types import SimpleNamespace

    import emt
    from apsam.app.cli.validate import other_mode_note
    from apsam.app.validation.results import dq_to_branch_pole

    eig = emt.closed_loop_eigen(emt.load_scenario("paper-sim"))
    osc = sorted((m.eigenvalue for m in eig.modes if m.eigenvalue.imag > 0),
                 key=lambda e: -e.real)
    poles = [dq_to_branch_pole(e, eig.f1_hz, "f1+fd") for e in osc[:2]]
    assert abs(complex(poles[0].real, poles[0].imag) - complex(poles[1].real, poles[1].imag)) > 1
    compared = dq_to_branch_pole(eig.critical_oscillatory().eigenvalue, eig.f1_hz, "f1+fd")
    other = next(p for p in poles if abs(p.real - compared.real) + abs(p.imag - compared.imag)
                 > 1e-6)

    def result(fit):
        return SimpleNamespace(ringdown=SimpleNamespace(pole=fit), eigen=compared,
                               final_overrides=())

    assert other_mode_note(result(compared), "paper-sim") is None
    note = other_mode_note(result(other), "paper-sim")
    assert note is not None and "another mode" in note


def test_krp_step_with_a_dip_shows_the_growing_mode(tmp_path, capsys):
    """The Krp step 0.2 -> 0.1 with a 2 %, 10 ms dip at the step excites the mode: the
    envelope of the grid current grows at the linearised model's rate (sigma = +0.85 1/s
    for rsc.kp = 0.1). The envelope is the peak-to-peak of 0.5 s windows from 1.5 s on (the
    faster modes have decayed by then, e^-7.3 x 1.3 s < 1e-4); its growth is fitted on a
    log scale. Measured 0.849 against 0.852 1/s; tolerance 0.03 1/s: a window's peak-to-peak
    samples the envelope within one 56 Hz period of its ends (0.018 s x 0.85 1/s, 1.5 % of
    the amplitude, over a fit across 2 s: < 0.01 1/s), and a slower mode's remainder."""
    import numpy as np

    import emt

    out = tmp_path / "krp-step"
    assert main(["simulate", "--scenario", "paper-sim", "--set", "rsc.kp=0.2", "--event",
                 "rsc.kp=0.1@0.2", "--dip", "0.02@0.2:0.21", "--t-end", "4", "--out",
                 str(out), "--json"]) == 0
    assert "excited" not in capsys.readouterr().err
    z = np.load(out / "waveforms.npz")
    t, x = z["t"], z["i_g_d"]
    starts = np.arange(1.5, 3.5 + 1e-9, 0.5)
    ptp = [np.ptp(x[(t >= a) & (t < a + 0.5)]) for a in starts]
    sigma_fit = np.polyfit(starts, np.log(ptp), 1)[0]
    eig = emt.closed_loop_eigen(emt.load_scenario("paper-sim", ["rsc.kp=0.1"]))
    sigma_eig = eig.critical_oscillatory().eigenvalue.real
    assert sigma_eig > 0
    assert abs(sigma_fit - sigma_eig) < 0.03, (sigma_fit, sigma_eig)
