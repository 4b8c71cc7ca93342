"""The shared ``apsam`` parser: behaviour every subcommand inherits."""

import pytest

from apsam.app.cli import build_parser


@pytest.mark.parametrize("value", ["-2e-3", "-1E+3", "-0.5", "-.5", "-7"])
def test_negative_numbers_in_any_form_are_values_in_every_subcommand(value):
    # argparse's own pattern has no exponent: "-2e-3" was read as an unknown option
    parser = build_parser()
    args = parser.parse_args(["sweep", "--scenario", "paper-sim", "--df", "1",
                              "--fmin", value, "--fmax", "10", "--out", "y.csv"])
    assert args.fmin == value
    args = parser.parse_args(["assess", "example", "--r", "0.05", "--l", value])
    assert float(args.l) == float(value)


def test_an_option_is_still_an_option():
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["sweep", "--scenario", "paper-sim", "--fmin", "--fmax"])
    assert exc.value.code == 2
