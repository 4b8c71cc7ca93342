"""Benchmark of the aggregated turbine's error (issue 29, item 4): the critical
sub-synchronous mode of a detailed farm against its one-turbine aggregate.

* Identical units: ten turbines at 9 m/s as ten entries at one bus against one entry with
  ``count = 10`` there (the aggregate is exact: the units' common mode is the aggregate's,
  their differential modes are extra), from the eigenvalues of both.
* A wind-speed spread: ``wind-farm``'s ten turbines at 9 + d (feeder a, 4 units), 9
  (feeder b, 3) and 9 - d m/s (feeder c, 3) for d = 0, 1, 2, 3 (d = 2 is the built-in
  11 / 9 / 7 m/s), against the aggregate of ``wind-farm-aggregated``'s topology (the three
  feeders in parallel) with one turbine at the mean wind (9 + 0.1 d m/s) and ``count = 10``.
  The critical mode of each from the eigenvalues of the whole (exact, dq frame) and from
  the assessment (:func:`apsam.network.assess_network` on the exact terminal admittances on
  :func:`apsam.app.farm_assessment.farm_plan`; ``--no-assess`` skips it);
  ``d_sigma = sigma_aggregate - sigma_detailed`` (1/s), ``d_omega`` likewise (rad/s).

Prints the tables and the machine's CPU, writes the figure
(:func:`apsam.plots.aggregation.plot_aggregation_error`) into ``--out``.

Run: ``python benchmarks/bench_farm_aggregation.py [--no-assess] [--out DIR]`` (about
1.5 min of CPU with the assessments on the project's 2-core machine).
"""

from __future__ import annotations

import argparse
import copy
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from machine import cpu_name as _machine  # noqa: E402

from apsam.app.farm_assessment import (  # noqa: E402
    assessment_network,
    critical_eigenvalue,
    exact_device_scans,
    farm_plan,
    subsynchronous_zero,
)
from apsam.network import assess_network  # noqa: E402
from apsam.plots.aggregation import save_aggregation_figure  # noqa: E402
from emt.farm.description import network_from_mapping, read_network_mapping  # noqa: E402
from emt.farm.equilibrium import operating_point  # noqa: E402
from emt.farm.linear import eigen  # noqa: E402
from emt.farm.packing import pack_network  # noqa: E402

W1 = 2 * np.pi * 50.0
SPREADS = (0.0, 1.0, 2.0, 3.0)
#: The turbines' own settings in wind-farm (its [[device]] set tables, without the wind).
UNIT_SET = {"grid": {"r_line_ohm": 0.0, "l_line_h": 0.0, "cs": 0.0}, "solver": {"settle_s": 3.0}}


def _toml(name: str) -> dict:
    return read_network_mapping(name)[0]


def _entry(name, bus, wind, count=1) -> dict:
    return {"name": name, "bus": bus, "scenario": "paper-hil", "count": count,
            "set": {**copy.deepcopy(UNIT_SET), "wind": {"speed_m_s": float(wind)}}}


def detailed(spread: float) -> dict:
    """wind-farm with feeder a at 9 + spread, b at 9, c at 9 - spread m/s."""
    data = _toml("wind-farm")
    wind = {"feeder-a": 9.0 + spread, "feeder-b": 9.0, "feeder-c": 9.0 - spread}
    data["device"] = [_entry(d["name"], d["bus"], wind[d["bus"]]) for d in data["device"]]
    data["scenario"]["network"] = f"wind-farm 9+-{spread:g}"
    return data


def aggregate(wind: float, count: int, entries: int = 1) -> dict:
    """wind-farm-aggregated's topology with ``entries`` entries of ``count`` turbines at
    ``wind`` m/s (one of 10, or ten of 1: the identical-units check)."""
    data = _toml("wind-farm-aggregated")
    data["device"] = [_entry(f"agg{k + 1}" if entries > 1 else "aggregate", "feeder", wind,
                             count) for k in range(entries)]
    data["scenario"]["network"] = f"aggregate x{count * entries} at {wind:g} m/s"
    return data


def solve(mapping: dict, assess: bool) -> dict:
    """The whole's critical sub-synchronous eigenvalue (dq) and, with ``assess``, the
    assessment's sub-synchronous pole (stationary, converted to dq on the member above f1)."""
    t0 = time.process_time()
    fp = pack_network(network_from_mapping(mapping, mapping["scenario"]["network"]))
    op = operating_point(fp)
    lam = critical_eigenvalue(eigen(fp, op.x0, op.pdev))
    out = {"lam": lam, "cpu_eig": time.process_time() - t0, "pole": None}
    if assess:
        t1 = time.process_time()
        net = assessment_network(fp)
        f = np.asarray(farm_plan(fp.network.f_hz).freq_hz, dtype=float)
        a = assess_network(exact_device_scans(fp, op, f), net)
        z = subsynchronous_zero(a, lam, fp.network.f_hz)
        if z is not None:
            # the dq value of the member nearer the eigenvalue's pair (either is the mode's)
            dq = z.zero - 1j * W1
            dq = dq if abs(dq - lam) <= abs(np.conj(dq) - lam) else np.conj(dq)
            out["pole"] = (complex(dq), z.uncertainty)
        out.update(resolved=a.resolved, count=a.rhp_zeros, cpu_assess=time.process_time() - t1)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-assess", action="store_true", help="eigenvalues only")
    ap.add_argument("--out", default="bench_farm_aggregation_out", help="figure directory")
    args = ap.parse_args(argv)
    assess = not args.no_assess
    print(f"machine: {_machine()}; python {platform.python_version()}")

    print("\nidentical units: 10 entries x 1 at 9 m/s vs 1 entry x 10 (one bus), eigenvalues")
    ten, one = solve(aggregate(9.0, 1, 10), False), solve(aggregate(9.0, 10), False)
    d = one["lam"] - ten["lam"]
    print(f"  10 x 1: {ten['lam'].real:+.6f} {ten['lam'].imag:+.4f}j   1 x 10: "
          f"{one['lam'].real:+.6f} {one['lam'].imag:+.4f}j   |d_sigma| {abs(d.real):.1e} "
          f"1/s |d_omega| {abs(d.imag):.1e} rad/s (bound 1e-3)")

    print("\nwind-speed spread 9 +- d m/s (feeders a / b / c), critical sub-synchronous mode, dq")
    head = (f"{'d m/s':>5} {'mean':>5} {'detailed sigma, omega':>24} {'aggregate sigma, omega':>24}"
            f" {'d_sigma':>8} {'d_omega':>8}")
    if assess:
        head += f" | {'assessed d_sigma':>16} {'d_omega':>8} {'det/agg verdict':>16} {'CPU s':>6}"
    print(head)
    rows = []
    for dw in SPREADS:
        det, agg = solve(detailed(dw), assess), solve(aggregate(9.0 + 0.1 * dw, 10), assess)
        rows.append((dw, det, agg))
        dl = agg["lam"] - det["lam"]
        line = (f"{dw:5.1f} {9 + 0.1 * dw:5.1f} {det['lam'].real:+9.4f} {det['lam'].imag:+13.3f}j "
                f"{agg['lam'].real:+9.4f} {agg['lam'].imag:+13.3f}j {dl.real:+8.4f} "
                f"{dl.imag:+8.3f}")
        if assess:
            if det["pole"] and agg["pole"]:
                dp = agg["pole"][0] - det["pole"][0]
                line += f" | {dp.real:+16.4f} {dp.imag:+8.3f}"
            else:
                line += f" | {'-':>16} {'-':>8}"
            verdict = "/".join(("unresolved" if not r["resolved"] else
                                "stable" if r["count"] == 0 else f"{r['count']} RHP")
                               for r in (det, agg))
            line += f" {verdict:>16} {det['cpu_assess'] + agg['cpu_assess']:6.1f}"
        print(line)
    if assess:
        worst = max(abs(r["pole"][0] - r_lam) for _, det, agg in rows
                    for r, r_lam in ((det, det["lam"]), (agg, agg["lam"])) if r["pole"])
        print(f"assessment vs eigenvalue, worst |pole - eigenvalue| over the table: {worst:.1e}")

    data = {"spread_m_s": [r[0] for r in rows],
            "detailed": {"sigma": [r[1]["lam"].real for r in rows],
                         "omega": [r[1]["lam"].imag for r in rows]},
            "aggregate": {"sigma": [r[2]["lam"].real for r in rows],
                          "omega": [r[2]["lam"].imag for r in rows]}}
    if assess:
        for key, i in (("detailed", 1), ("aggregate", 2)):
            data[f"assessed_{key}"] = {
                "sigma": [r[i]["pole"][0].real if r[i]["pole"] else np.nan for r in rows],
                "omega": [r[i]["pole"][0].imag if r[i]["pole"] else np.nan for r in rows],
                "sigma_unc": [r[i]["pole"][1][0] if r[i]["pole"] else np.nan for r in rows],
                "omega_unc": [r[i]["pole"][1][1] if r[i]["pole"] else np.nan for r in rows]}
    paths = save_aggregation_figure(data, args.out, overwrite=True)
    print("figure: " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
