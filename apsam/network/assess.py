"""APSAM on n ports: device scans on a described network, assessed from the data alone.

:func:`assess_network` forms ``D = det(I + Z_net blockdiag(count_i Y_i))`` on the scans'
common frequencies (:mod:`.determinant`; the scans mirror-completed as the single port's,
the samples at poles of ``Z_net`` on the axis dropped and those poles treated by
:func:`apsam.determinant.axis_pole_factor` as :func:`apsam.assess.prepare` does), reads its
winding (:func:`.verdict.read_samples`), fits every scan (:mod:`.fit`), closes the fits with
the exact network (:mod:`.realisation`) for an independent count and the critical pole, and
decides (:func:`.verdict.decide`); each device's share of the critical mode from
:mod:`.share`. Method: ``docs/method/network.md``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
from threadpoolctl import threadpool_limits

from ..assess import MIN_POINTS, axis_pole_alphas, check_noise_and_mirror
from ..determinant import axis_pole_factor
from ..errors import InputError
from ..model.realisation import FAR_FACTOR
from ..model.route import ModelZero
from ..noise import estimate_noise_rel, per_point_summary, reference_level, uncertainty_at
from ..response import FREQ_ATOL_HZ, FrequencyResponse
from . import realisation as rl
from .description import AssessmentNetwork
from .determinant import network_determinant, network_noise_std
from .fit import DeviceModel, fit_device_model
from .hybrid import hybrid_count, suspects
from .share import device_shares
from .verdict import Decision, decide, model_closure, read_samples

TWO_PI = 2.0 * np.pi


@dataclasses.dataclass(frozen=True)
class NetworkData:
    """The samples assessed: ``freq_hz`` (Hz), each port's admittance ``y`` (one unit, S),
    ``z`` (``Z_net``, ohm), the axis poles (Hz) and their ``alphas`` (rad/s), ``factor``,
    ``d_raw`` and ``d = d_raw factor``, ``notes``; ``u`` each scan's per-point errors
    (``(n, 2, 2)`` or None)."""

    freq_hz: np.ndarray
    y: list[np.ndarray]
    z: np.ndarray
    poles: tuple[float, ...]
    alphas: tuple[float, ...]
    factor: np.ndarray
    d_raw: np.ndarray
    d: np.ndarray
    notes: list[str]
    u: tuple = ()


def _ordered(devices, net: AssessmentNetwork) -> list[FrequencyResponse]:
    names = [p.name for p in net.ports]
    if isinstance(devices, Mapping):
        missing = [n for n in names if n not in devices]
        if missing:
            raise InputError(f"{net.source}: [[port]] {missing[0]!r} has no device scan "
                             f"(scans: {', '.join(map(str, devices))})")
        return [devices[n] for n in names]
    devices = list(devices)
    if len(devices) != len(names):
        raise InputError(f"{net.source}: {len(names)} ports, {len(devices)} device scans")
    return devices


def _one_sided(freq_hz: np.ndarray, f1_hz: float) -> bool:
    fm = 2.0 * f1_hz - freq_hz
    outside = (fm < freq_hz[0] - FREQ_ATOL_HZ) | (fm > freq_hz[-1] + FREQ_ATOL_HZ)
    return bool(outside.mean() > 0.5)


def prepare_network(devices, net: AssessmentNetwork, complete_mirror="auto") -> NetworkData:
    """Admittances, mirror completion, the axis-pole samples dropped, D (module docstring).

    Raises
    ------
    InputError
        Scans on other frequencies or fundamentals than each other or the network, or too
        few samples.
    """
    notes: list[str] = []
    ys = []
    for port, dev in zip(net.ports, _ordered(devices, net), strict=True):
        y = dev if dev.kind == "admittance" else dev.inverted()
        if abs(y.f1_hz - net.f1_hz) > 1e-9:
            raise InputError(f"device {port.name!r}: f1 = {y.f1_hz:g} Hz, the network's "
                             f"f_hz = {net.f1_hz:g} Hz")
        mirror = _one_sided(y.freq_hz, y.f1_hz) if complete_mirror == "auto" \
            else complete_mirror
        if mirror:
            y = y.completed_by_mirror()
            notes.append(f"device {port.name!r}: completed by the mirror relation (a "
                         "balanced three-phase device assumed)")
        ys.append(y)
    f = ys[0].freq_hz
    for port, y in zip(net.ports[1:], ys[1:], strict=True):
        if y.freq_hz.shape != f.shape or np.max(np.abs(y.freq_hz - f)) > FREQ_ATOL_HZ:
            raise InputError(f"device {port.name!r}: its frequencies differ from device "
                             f"{net.ports[0].name!r}'s (the scans must share one plan)")
    poles = rl.axis_poles_hz(net)
    keep = np.ones(f.size, dtype=bool)
    for fp in poles:
        keep &= np.abs(f - fp) > FREQ_ATOL_HZ
    if not keep.all():
        notes.append("dropped the samples at " + ", ".join(f"{v:g} Hz" for v in f[~keep])
                     + ", where Z_net is infinite")
    f = f[keep]
    if f.size < MIN_POINTS:
        raise InputError(f"the device scans have {f.size} usable samples; at least "
                         f"{MIN_POINTS} are needed")
    z = net.impedance(f)
    finite = np.isfinite(z).all(axis=(1, 2))
    if not finite.all():
        # a sample where Z_net is singular though the network's modes list no axis pole
        # there (seen: wind-farm-aggregated with its series C bypassed, at 0 and 100 Hz):
        # dropped all the same, never assessed as a number
        notes.append("dropped the samples at " + ", ".join(f"{v:g} Hz" for v in f[~finite])
                     + ", where Z_net is not finite")
        keep[np.flatnonzero(keep)[~finite]] = False
        f, z = f[finite], z[finite]
        if f.size < MIN_POINTS:
            raise InputError(f"the device scans have {f.size} usable samples; at least "
                             f"{MIN_POINTS} are needed")
    y_list = [y.matrix[keep] for y in ys]
    u_list = tuple(None if y.uncertainty is None else y.uncertainty[keep] for y in ys)
    d_raw = network_determinant(z, y_list, net.counts)
    alphas = axis_pole_alphas(f, poles) if poles else ()
    factor = axis_pole_factor(f, poles, alphas) if poles else np.ones(f.size, dtype=complex)
    return NetworkData(f, y_list, z, poles, alphas, factor, d_raw, d_raw * factor, notes,
                       u_list)


def _model_det(net, models, counts, s) -> np.ndarray:
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    return network_determinant(net.impedance_msd_at(s), [m.transfer(s) for m in models],
                               counts)


def _partner(zeros: np.ndarray, other: np.ndarray, i: int) -> complex | None:
    """``other``'s zero nearest ``zeros[i]`` when ``zeros[i]`` is nearest it back."""
    if other.size == 0:
        return None
    j = int(np.argmin(np.abs(other - zeros[i])))
    return complex(other[j]) if int(np.argmin(np.abs(zeros - other[j]))) == i else None


def model_zeros(data: NetworkData, net: AssessmentNetwork, fits: list[DeviceModel],
                levels) -> tuple[ModelZero, ...]:
    """The zeros of D from the closed loop of the fits (rightmost first), each with its
    one-sigma uncertainty: the spread to the companions' closed loop, and D's noise at the
    zero's frequency over ``|D'(z)|`` (``levels``: each scan's relative level, the larger of
    its noise and its fit's residual; or, for a scan with per-point errors, ``(u, inflate)``:
    its errors at the zero's frequency times the fit residual over its level where above 1),
    combined as :mod:`apsam.model.route` does."""
    f, f1 = data.freq_hz, net.f1_hz
    far = FAR_FACTOR * max(abs(f[0] - f1), abs(f[-1] - f1)) * TWO_PI
    hidden = rl.hidden_modes(net)

    def zeros_of(models):
        z = rl.closed_loop_zeros(net, models, net.counts, hidden)
        return z[np.abs(z - 1j * TWO_PI * f1) <= far]

    models = [m.model for m in fits]
    zeros = zeros_of(models)
    zeros = zeros[np.argsort(-zeros.real, kind="stable")]
    other = zeros_of([m.companion for m in fits])
    out = []
    for i, z in enumerate(zeros):
        partner = _partner(zeros, other, i)
        dz = 0j if partner is None else partner - z
        axis = np.array([1j * z.imag])
        at = [lv if np.isscalar(lv) else uncertainty_at(f, lv[0], z.imag / TWO_PI) * lv[1]
              for lv in levels]
        std = network_noise_std(net.impedance_msd_at(axis), [m.transfer(axis) for m in models],
                                net.counts, at)[0]
        h = 1e-6 * max(abs(z), 1.0)
        dd = (_model_det(net, models, net.counts, z + h)[0]
              - _model_det(net, models, net.counts, z - h)[0]) / (2 * h)
        u_n = std / abs(dd) if dd != 0 and np.isfinite(dd) else np.inf
        unc = (float(np.hypot(dz.real, u_n)), float(np.hypot(dz.imag, u_n)))
        out.append(ModelZero(complex(z), unc, bool(f[0] <= z.imag / TWO_PI <= f[-1])))
    return tuple(out)


@dataclasses.dataclass(frozen=True)
class NetworkAssessment:
    """The n-port assessment: ``stable``, ``rhp_zeros`` (None where unknown), ``resolved``,
    ``notes``, ``decision`` (:class:`.verdict.Decision`), ``critical_pole`` (a
    :class:`apsam.model.route.ModelZero` or None), ``shares`` (port name -> share of the
    critical mode, :mod:`.share`), ``zeros`` (the model's), ``fits``, ``data``, ``extra``."""

    stable: bool
    rhp_zeros: int | None
    resolved: bool
    notes: list[str]
    decision: Decision
    critical_pole: ModelZero | None
    shares: dict[str, float]
    zeros: tuple[ModelZero, ...] | None
    fits: tuple[DeviceModel, ...]
    data: NetworkData
    extra: dict

    def to_json(self) -> dict:
        """JSON-ready dict (the single port's ``stable``, ``rhp_zeros``, ``resolved``,
        ``warnings``, ``critical_pole``, ``unresolved``, plus ``ports``, ``shares``)."""
        dec = self.decision
        return {"stable": self.stable, "rhp_zeros": self.rhp_zeros, "resolved": self.resolved,
                "warnings": list(self.notes),
                "critical_pole": None if self.critical_pole is None
                else self.critical_pole.to_json(),
                "shares": dict(self.shares),
                "unresolved": [u.to_json() for u in dec.unresolved],
                "crossings": [c.to_json() for c in self.extra["crossings"]],
                "winding_rhp_zeros": dec.samples_count, "model_rhp_zeros": dec.model_count,
                "counts_agree": dec.agrees,
                "ports": [{"name": p, "count": c, **f.to_json()} for p, c, f in zip(
                    self.extra["ports"], self.extra["counts"], self.fits, strict=True)],
                # the rest of extra, but not what the keys above already say in full (its
                # "ports" is the names alone, which would overwrite the per-port fits)
                **{k: v for k, v in self.extra.items()
                   if k not in ("crossings", "ports", "counts")}}


def assess_network(devices, network: AssessmentNetwork, *, noise_rel: float | None = None,
                   complete_mirror="auto", use_uncertainty: bool = False,
                   fits=None) -> NetworkAssessment:
    """Assess the stability of device scans on a network (module docstring).

    Parameters
    ----------
    devices : sequence or mapping of FrequencyResponse
        One unit's scan per port (in port order, or by port name), admittance (S) or
        impedance (ohm, inverted), MSD, on one frequency plan.
    network : AssessmentNetwork
        :func:`.description.load_network`.
    noise_rel : float, optional
        Declared relative noise of every scan; None estimates each scan's
        (:func:`apsam.noise.estimate_noise_rel`).
    complete_mirror : {"auto", True, False}
        As :func:`apsam.assess.assess`.
    use_uncertainty : bool
        With ``noise_rel`` None and every scan carrying per-point errors (a sweep's bars,
        ``FrequencyResponse.uncertainty``): each scan's own errors in place of one estimated
        level (fit weights and targets, D's noise per sample, the zeros' noise terms), as
        :func:`apsam.assess.assess`'s ``use_uncertainty``; the estimates are reported
        beside them (``extra["noise"]``).
    fits : sequence of DeviceModel, optional
        The device models of an earlier assessment of the same scans (``.fits``), reused:
        the devices are fixed while the network changes (:mod:`.margin`); default: fitted.

    Returns
    -------
    NetworkAssessment
    """
    check_noise_and_mirror(noise_rel, complete_mirror)
    with threadpool_limits(limits=1, user_api="blas"):
        return _assess(devices, network, noise_rel, complete_mirror, use_uncertainty, fits)


def _noise_report(data: NetworkData, noise_rel, estimated: list[float], per_point: bool
                  ) -> dict:
    """``extra["noise"]``: the noise model used (``"per-point"``, ``"estimated"``,
    ``"declared"``), the estimates beside it and, per scan with per-point errors, their
    median and largest (as the single port's ``extra["noise"]``)."""
    out = {"model": "per-point" if per_point else (
        "estimated" if noise_rel is None else "declared"), "estimated_rel": estimated}
    with_u = [u for u in data.u if u is not None]
    if with_u:
        out["per_point"] = [None if u is None else per_point_summary(u) for u in data.u]
    return out


def _model_d_hz(data: NetworkData, net: AssessmentNetwork, fits):
    """The model's D at frequencies (Hz) on the axis, axis-pole factor applied."""
    models = [m.model for m in fits]

    def d_model(freq_hz):
        x = np.asarray(freq_hz, dtype=float)
        with np.errstate(all="ignore"):
            return _model_det(net, models, net.counts, 1j * TWO_PI * x) * axis_pole_factor(
                x, data.poles, data.alphas)
    return d_model


def _path(data: NetworkData, net: AssessmentNetwork, d_std: np.ndarray, fits):
    """Rule 1, the curve closed past the data's ends by the model's D
    (:func:`.verdict.model_closure`) where every fit reached its target (``fits``), else by
    the ends' slopes. Why the model's: ``D ~ c s^(2p)`` on an inductive network is reached
    only past the network's resonances with its shunt capacitors, beyond the data (measured:
    two devices on the test network of ``tests/test_network_assess.py``, end slopes 4.5 and
    4.0, a gap of 1.83 rad within the ends' limit, and the ends' closure a turn off)."""
    f = data.freq_hz
    ends = read_samples(f, data.d, net.f1_hz, d_std)
    if fits is None:
        return ends, ""
    models = [m.model for m in fits]

    def d_at(s):
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        out = _model_det(net, models, net.counts, s)
        for fp, alpha in zip(data.poles, data.alphas, strict=True):
            sp = 2j * np.pi * fp
            out = out * (s - sp) / (s - sp + alpha)
        return out

    with np.errstate(all="ignore"):
        closure, ok = model_closure(f, data.d, net.f1_hz, d_at)
    if not ok or not np.isfinite(closure):
        return ends, ("the model's D does not meet the samples at the data's ends: the curve "
                      "is closed by the ends' slopes")
    path = read_samples(f, data.d, net.f1_hz, d_std, closure_rad=closure)
    note = (f"the D curve is closed past the data's ends by the model's D "
            f"({closure / TWO_PI:.2f} turns clockwise; D's end slopes "
            f"{path.wind.slopes[0]:.2f}, {path.wind.slopes[1]:.2f})")
    if ends.count is not None and path.count is not None and ends.count != path.count:
        note += (f"; the ends' slopes alone would close it to {ends.count} RHP zero(s): they "
                 "have not reached D's asymptote")
    return path, note


def _assess(devices, net, noise_rel, complete_mirror, use_uncertainty=False, fitted=None
            ) -> NetworkAssessment:
    data = prepare_network(devices, net, complete_mirror)
    f = data.freq_hz
    est = [estimate_noise_rel(f, y) for y in data.y] if noise_rel is None else []
    estimated = [float(v) if np.isfinite(v) else 0.0 for v in est]
    per_point = (use_uncertainty and noise_rel is None and bool(data.u)
                 and all(u is not None for u in data.u))
    if per_point:
        noise = [reference_level(y, u) for y, u in zip(data.y, data.u, strict=True)]
        d_levels = list(data.u)
    else:
        noise = estimated if noise_rel is None else [float(noise_rel)] * len(data.y)
        d_levels = noise
    d_std = network_noise_std(data.z, data.y, net.counts, d_levels) * np.abs(data.factor)
    fits: list[DeviceModel] = []
    zeros, why = None, ""
    try:
        with np.errstate(all="ignore"):
            fits = list(fitted) if fitted is not None else [
                fit_device_model(f, y, net.f1_hz, lv, uncertainty=u if per_point else None)
                for y, lv, u in zip(data.y, noise, data.u or [None] * len(data.y), strict=True)]
            if len(fits) != len(data.y):
                raise InputError(f"{len(fits)} device models for {len(data.y)} ports")
            if per_point:
                levels = [(u, max(1.0, m.fit_residual / lv) if lv > 0 else 1.0)
                          for u, lv, m in zip(data.u, noise, fits, strict=True)]
            else:
                levels = [max(lv, m.fit_residual) for lv, m in zip(noise, fits, strict=True)]
            zeros = model_zeros(data, net, fits, levels)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
        why = f"the model route failed ({exc})"
    short = [p.name for p, m in zip(net.ports, fits, strict=False) if not m.converged]
    if short:
        why = "the fits of " + ", ".join(short) + " stop short of their noise target"
    model_ok = not short and zeros is not None
    path, closure_note = _path(data, net, d_std, fits if model_ok else None)
    poles = np.concatenate([m.poles for m in fits]) if fits else np.zeros(0)
    sus, hyb = [], None
    if zeros is not None:
        sus = suspects(f, zeros, poles, path.ambiguous)
        if sus and path.count is not None:
            hyb = hybrid_count(f, data.d, net.f1_hz, sus, _model_d_hz(data, net, fits), zeros,
                               poles, data.poles, path.closure_rad)
    dec = decide(f, net.f1_hz, path, zeros, poles, model_ok, why, sus, hyb)
    if closure_note:
        dec.notes.insert(0, closure_note)
    shares = {}
    if dec.critical is not None:
        vals = device_shares(net, [m.model for m in fits], net.counts, dec.critical.zero)
        shares = {p.name: float(v) for p, v in zip(net.ports, vals, strict=True)}
    extra = {"network": net.describe(), "f1_hz": net.f1_hz, "axis_poles_hz": list(data.poles),
             "noise_rel": noise, "ports": [p.name for p in net.ports],
             "noise": _noise_report(data, noise_rel, estimated, per_point),
             "counts": list(net.counts), "crossings": path.crossings,
             "end_degree": int(path.wind.degree),
             "zeros_in_band": [] if zeros is None else [
                 z.to_json() for z in zeros if z.in_band and z.zero.real > -50.0]}
    return NetworkAssessment(
        stable=bool(dec.resolved and dec.count == 0), rhp_zeros=dec.count,
        resolved=dec.resolved, notes=[*data.notes, *dec.notes], decision=dec,
        critical_pole=dec.critical, shares=shares, zeros=zeros, fits=tuple(fits), data=data,
        extra=extra)
