"""Stability margins of a network from its devices' scans (``apsam margin --network``).

One network parameter moves while the devices stay as scanned (the screening assumption of
the single port's margin, :mod:`apsam.margin`): the compensation level ``k`` of the network's
series-compensated branch (``X_C = k X_L`` at f1, its ``L``; ``k = 0``: the capacitor
bypassed), or the units online of a port, ``count`` (a one-port network) or ``PORT.count``.
The devices are fitted once (their scans do not change with the network) and every value of
the parameter is assessed with every rule of :func:`.assess.assess_network` on those fits; the
boundary between two values whose resolved counts differ is where the critical zero (the
model's rightmost, :func:`.assess.model_zeros`) crosses the axis, found by Brent's method in
the parameter (``count`` is an integer: the boundary is the first count of the other side),
its uncertainty the zero's over ``|d sigma / d p|``. The result is a
:class:`apsam.margin.results.MarginResult`: the single port's JSON, plus the network's name.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from ..errors import InputError
from ..margin.results import Boundary, MarginResult
from .assess import assess_network, model_zeros, prepare_network
from .description import AssessmentNetwork

TWO_PI = 2.0 * np.pi

#: Values of the parameter evaluated (evenly spaced; ``count``: every integer when fewer).
DEFAULT_POINTS = 21


@dataclasses.dataclass(frozen=True)
class NetworkFamily:
    """``p -> network``: ``name``, ``unit``, ``description``, ``at`` (callable), ``integer``
    (p is a count), ``minimum``, ``operating`` (the network's own value)."""

    name: str
    unit: str
    description: str
    at: object
    integer: bool
    minimum: float
    operating: float | None


def _compensated(net: AssessmentNetwork):
    with_c = [b for b in net.branches if b.c_series_f is not None]
    if len(with_c) != 1:
        names = ", ".join(f"{b.src}:{b.dst}" for b in with_c) or "none"
        raise InputError(f"--vary k: the network needs exactly one series-compensated "
                         f"branch (c_series_f), it has {len(with_c)} ({names})")
    return with_c[0]


def network_family(net: AssessmentNetwork, name: str) -> NetworkFamily:
    """The family of ``net`` for parameter ``name`` (``k``, ``count``, ``PORT.count``)."""
    w1 = TWO_PI * net.f1_hz
    if name == "k":
        br = _compensated(net)
        k0 = 1.0 / (w1 * w1 * br.l_h * br.c_series_f)

        def at(k: float) -> AssessmentNetwork:
            c = None if k == 0 else 1.0 / (k * w1 * w1 * br.l_h)
            rows = tuple(dataclasses.replace(b, c_series_f=c) if b is br else b
                         for b in net.branches)
            return dataclasses.replace(net, branches=rows)

        return NetworkFamily("k", "-", f"compensation level of branch {br.src}:{br.dst} "
                             "(X_C = k X_L at f1)", at, False, 0.0, float(k0))
    port = None
    if name == "count":
        if len(net.ports) != 1:
            raise InputError(f"--vary count: the network has {len(net.ports)} ports; name "
                             "one: PORT.count (ports: "
                             f"{', '.join(p.name for p in net.ports)})")
        port = net.ports[0]
    elif name.endswith(".count"):
        names = {p.name: p for p in net.ports}
        port = names.get(name[:-len(".count")])
        if port is None:
            raise InputError(f"--vary {name}: no port {name[:-len('.count')]!r} (ports: "
                             f"{', '.join(names)})")
    if port is None:
        raise InputError(f"--vary {name}: with --network the parameter is k, count or "
                         "PORT.count")

    def at_count(n: float) -> AssessmentNetwork:
        rows = tuple(dataclasses.replace(p, count=round(n)) if p is port else p
                     for p in net.ports)
        return dataclasses.replace(net, ports=rows)

    return NetworkFamily(name, "units", f"units online at port {port.name}", at_count, True,
                         1.0, float(port.count))


def _values(fam: NetworkFamily, lo: float, hi: float, points: int) -> np.ndarray:
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError(f"--vary {fam.name}: the range must be finite with LO < HI")
    if lo < fam.minimum:
        raise InputError(f"--vary {fam.name}: the range must start at >= {fam.minimum:g}")
    if fam.integer:
        if lo != int(lo) or hi != int(hi):
            raise InputError(f"--vary {fam.name}: a count takes whole numbers")
        n = int(hi - lo) + 1
        return np.unique(np.round(np.linspace(lo, hi, min(n, points))))
    return np.linspace(lo, hi, points)


def _critical(a):
    """``(sigma, omega, sigma_unc, omega_unc)`` of an assessment's critical pole (nan)."""
    cp = a.critical_pole
    if cp is None:
        return (np.nan,) * 4
    return cp.zero.real, cp.zero.imag, cp.uncertainty[0], cp.uncertainty[1]


def network_margin(devices, network: AssessmentNetwork, name: str, lo: float, hi: float, *,
                   points: int = DEFAULT_POINTS, noise_rel: float | None = None,
                   use_uncertainty: bool = False) -> MarginResult:
    """The critical pole's locus and the stability boundaries as one network parameter
    moves (module docstring).

    Parameters
    ----------
    devices : sequence or mapping of FrequencyResponse
        One unit's scan per port, as :func:`.assess.assess_network` takes them.
    network : AssessmentNetwork
    name : str
        ``k`` (-), ``count`` or ``PORT.count`` (units).
    lo, hi : float
        The range (the parameter's unit; whole numbers for a count).
    points : int
        Values evaluated (>= 3).
    noise_rel, use_uncertainty
        As :func:`.assess.assess_network`.

    Returns
    -------
    MarginResult
    """
    if points < 3:
        raise InputError(f"--points must be >= 3, got {points}")
    fam = network_family(network, name)
    p = _values(fam, float(lo), float(hi), int(points))
    base = assess_network(devices, fam.at(p[0]), noise_rel=noise_rel,
                          use_uncertainty=use_uncertainty)
    fits = base.fits
    runs = [base] + [assess_network(devices, fam.at(v), noise_rel=noise_rel,
                                    use_uncertainty=use_uncertainty, fits=fits)
                     for v in p[1:]]
    crit = np.array([_critical(a) for a in runs], dtype=float)
    resolved = np.array([a.resolved and a.critical_pole is not None for a in runs])
    rhp = np.array([-1 if a.rhp_zeros is None else a.rhp_zeros for a in runs], dtype=int)
    notes: list[str] = []
    if not base.fits or not all(m.converged for m in base.fits):
        notes.append("the device fits stop short of their noise target: the locus is the "
                     "samples' critical pole where resolved, the boundaries only between "
                     "resolved values")
    boundaries = _boundaries(devices, fam, p, runs, fits, noise_rel, use_uncertainty, notes)
    unresolved = int(np.sum(~resolved))
    if unresolved:
        notes.append(f"{unresolved} of {p.size} values of {fam.name} unresolved: no boundary "
                     "is placed across them")
    notes.append(f"network {network.name!r}: {fam.description}; the devices fixed as "
                 "scanned, fitted once")
    closest = None
    if not boundaries and np.isfinite(crit[:, 0]).any():
        i = int(np.nanargmax(crit[:, 0]) if (rhp[resolved] == 0).all()
                else np.nanargmin(crit[:, 0]))
        closest = {"value": float(p[i]), "real": float(crit[i, 0]), "imag": float(crit[i, 1])}
    per_point = any(a.extra.get("noise", {}).get("model") == "per-point" for a in runs)
    return MarginResult(parameter=fam.name, unit=fam.unit, range=(float(lo), float(hi)),
                        p=p, real=crit[:, 0], imag=crit[:, 1], resolved=resolved, rhp=rhp,
                        window=np.zeros(p.size, dtype=int), boundaries=tuple(boundaries),
                        operating=fam.operating, closest=closest, warnings=tuple(notes),
                        f1_hz=float(network.f1_hz),
                        real_uncertainty=crit[:, 2] if per_point else None,
                        imag_uncertainty=crit[:, 3] if per_point else None,
                        noise_model="per-point" if per_point else "declared")


def _rightmost_sigma(devices, fam, v, fits) -> float:
    """The real part of the model's rightmost zero at ``p = v`` (1/s; nan: none): the fits
    reused, the network's D and closed loop at ``v`` (a zero's place does not depend on the
    noise levels, only its uncertainty)."""
    net = fam.at(v)
    data = prepare_network(devices, net)
    zeros = model_zeros(data, net, list(fits), [1.0] * len(fits))
    return zeros[0].zero.real if zeros else float("nan")


def _boundaries(devices, fam, p, runs, fits, noise_rel, use_uncertainty, notes):
    """Boundaries between consecutive resolved values whose counts differ."""
    from scipy.optimize import brentq

    out = []
    ok = [i for i, a in enumerate(runs) if a.resolved and a.rhp_zeros is not None]
    for i, j in itertools.pairwise(ok):
        a, b = runs[i], runs[j]
        if a.rhp_zeros == b.rhp_zeros:
            continue
        lo, hi = float(p[i]), float(p[j])
        if j != i + 1:
            notes.append(f"the count changes from {a.rhp_zeros} at {fam.name} = {lo:g} to "
                         f"{b.rhp_zeros} at {hi:g} across unresolved values: no boundary "
                         "placed there")
            continue
        if fam.integer:
            out.append(Boundary(hi, 0.5, a.rhp_zeros, b.rhp_zeros, method="count"))
            continue

        def sigma(v):
            return _rightmost_sigma(devices, fam, v, fits)

        s_lo, s_hi = sigma(lo), sigma(hi)
        if not (np.isfinite(s_lo) and np.isfinite(s_hi) and s_lo * s_hi < 0):
            # the count changes but the rightmost zero does not cross between the two: the
            # bracket is the boundary's (its half-width the uncertainty)
            notes.append(f"the boundary in [{lo:g}, {hi:g}] is the count's bracket: the "
                         "model's rightmost zero does not cross the axis between them")
            out.append(Boundary(0.5 * (lo + hi), 0.5 * (hi - lo), a.rhp_zeros, b.rhp_zeros,
                                method="count"))
            continue
        v = float(brentq(sigma, lo, hi, xtol=1e-9 * max(abs(hi), 1.0)))
        h = 1e-4 * (hi - lo)
        v0, v1 = max(v - h, lo), min(v + h, hi)
        slope = (sigma(v1) - sigma(v0)) / (v1 - v0)
        at = assess_network(devices, fam.at(v), noise_rel=noise_rel,
                            use_uncertainty=use_uncertainty, fits=fits)
        cp = at.critical_pole
        zero = complex(np.nan, np.nan) if cp is None else complex(cp.zero)
        unc = (cp.uncertainty[0] / abs(slope) if cp is not None and slope
               and np.isfinite(slope) else None)
        out.append(Boundary(v, None if unc is None else float(unc), a.rhp_zeros, b.rhp_zeros,
                            zero=zero, slope=float(slope)))
    return out
