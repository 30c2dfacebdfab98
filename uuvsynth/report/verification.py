"""report — verification: the ``verify`` document (SPEC B4), its text and the NPZ of ``--save``."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from ..io.output import fmt as _fmt
from ..io.output import plain
from .analysis import describe_topology
from .certification import any_order_document, any_order_lines, network_document, network_lines

if TYPE_CHECKING:
    from ..io.config import Topology
    from ..study.verification import RunMetrics, Verification


def _metrics_document(m: RunMetrics, limits) -> dict:
    doc = {"e_p": m.e_p, "e_v": m.e_v}
    if m.e_d is not None:
        doc["e_d"] = m.e_d
    doc.update(settling_time=m.settling_time, peak_u=m.peak_u, min_distance=m.min_distance,
               saturation_fraction=m.saturation_fraction)
    if m.peak_tau is not None:
        doc.update(peak_tau=list(m.peak_tau), tau_limits=limits)
    return doc


def impairments_document(v: Verification) -> dict:
    """What was simulated: the sensing, communication and actuator models and their numbers."""
    s, act = v.settings, v.actuators
    return {
        "idealised": s.idealised,
        "sensing": {"rate": s.sensing.rate, "noise": s.sensing.noise, "angle_noise": s.sensing.angle_noise,
                    "latency": s.sensing.latency},
        "comms": {"rate": s.comms.rate, "delay": s.comms.delay, "loss": s.comms.loss,
                  **({"extrapolate": True} if s.comms.extrapolate else {})},
        "actuators": {"source": act.source, "limits": act.limits, "time_constant": act.time_constant,
                      "accel_limit": act.accel_limit, "deso_input": act.deso_input},
    }


def verification_document(v: Verification, gains_source: str, certified: bool, network=None, *, topology=None,
                          any_order=None) -> dict:
    """``verify --json`` (SPEC B4), with the impairments that were simulated (and, for a network,
    ``certificate.network``: the network certificate of the gains for it; for ``order: any``,
    ``certificate.any_order`` and the runs on the worst signal found)."""
    models = {}
    for r in v.models:
        entry = {"deso": _metrics_document(r.deso, v.actuators.limits)}
        if r.baseline is not None:
            entry["baseline"] = _metrics_document(r.baseline, v.actuators.limits)
            entry["baseline_ratio"] = r.baseline_ratio
        models[r.model] = entry
    th = v.thresholds
    s = v.settings
    extra = {} if network is None else {"certificate": {"network": network_document(network)}}
    if any_order is not None:
        extra.setdefault("certificate", {})["any_order"] = any_order_document(any_order)
    return plain({
        "passed": v.passed,
        "failures": list(v.failures),
        "thresholds": {"e_p": th.e_p, "e_v": th.e_v, "e_d": th.e_d, "baseline_ratio": th.baseline_ratio,
                       "saturation_fraction": th.saturation_fraction},
        "models": models,
        "evidence": v.evidence,
        "impairments": impairments_document(v),
        "gains": {"source": gains_source, "certified": certified},
        "run": {"duration": s.duration, "dt": s.dt, "seed": s.seed, "uncertainty": s.uncertainty,
                "disturbance": _disturbance_label(s), "start": {"spread": s.start.spread, "yaw": s.start.yaw},
                "leader": {"start": list(s.leader.start), "velocity": list(s.leader.velocity)},
                "integration": integration_document(v.trajectories[0].integration)},
        **extra,
        **({} if v.worst is None else {"worst_signal": _worst_document(v.worst, topology)}),
    })


def _worst_document(w: Verification, topology: Topology) -> dict:
    """``order: any``: the runs on the worst signal found — its schedule, verdict and metrics."""
    from ..certificate.anyorder import cyclic_document

    return {"schedule": cyclic_document(w.schedule, [m.name for m in topology.modes]),
            "passed": w.passed, "failures": list(w.failures),
            "models": {r.model: {"deso": _metrics_document(r.deso, w.actuators.limits)} for r in w.models}}


def integration_document(i) -> dict:
    return {"method": i.plan.method, "dt": i.plan.dt, "step": i.plan.h, "fastest_rate": i.plan.fastest_rate,
            "h_mu": i.plan.stiffness, "steps": i.steps, "error_estimate": i.error_estimate}


def integration_text(i) -> str:
    p = i.plan
    how = {"rk4": "RK4 at the grid step", "auto": "RK4, step from the closed-loop spectrum",
           "exact": "exact (matrix exponentials between events; RK4 where an input limit binds)"}[p.method]
    return (f"integration: {how}, h = {p.h:g} s (|h μ| = {p.stiffness:.3g}, μ = {p.fastest_rate:.4g} 1/s), "
            f"{i.steps} steps, local error estimate {i.error_estimate:.2g}")


def _disturbance_label(s) -> str:
    return s.disturbance if isinstance(s.disturbance, str) else "custom"


def impairments_text(v: Verification) -> str:
    """One line: which impairments the runs were flown with."""
    s, act = v.settings, v.actuators
    if s.idealised:
        return "idealised: continuous noise-free sensing, no delay, unlimited thrust"
    parts = []
    sn, cm = s.sensing, s.comms
    if sn.ideal:
        parts.append("continuous exact sensing")
    else:
        rate = "continuous" if sn.rate is None else f"{sn.rate:g} Hz"
        parts.append(f"sensing {rate}, noise {sn.noise:g} m / {sn.angle_noise:g} rad, latency {sn.latency:g} s")
    if cm.ideal:
        parts.append("instant comms")
    else:
        rate = "continuous" if cm.rate is None else f"{cm.rate:g} Hz"
        parts.append(f"comms {rate}, delay {cm.delay:g} s, loss {100 * cm.loss:g} %"
                     + (", timestamped packets" if cm.extrapolate else ""))
    if not act.limited:
        parts.append("unlimited thrust")
    else:
        bits = []
        if act.limits is not None:
            bits.append("|τ| ≤ [" + ", ".join(_fmt(x, 3) for x in act.limits) + "] N, N m")
        if act.time_constant is not None:
            bits.append("lag [" + ", ".join(_fmt(x, 3) for x in act.time_constant) + "] s")
        if act.accel_limit is not None:
            bits.append("linear |u| ≤ [" + ", ".join(_fmt(x, 3) for x in act.accel_limit) + "]")
        parts.append(f"actuators {act.source}: {', '.join(bits)}; DESO integrates the {act.deso_input} input")
    return "impairments: " + "; ".join(parts)


def _header(topology: Topology, gains_source: str, certified: bool, network=None, any_order=None) -> list[str]:
    return [describe_topology(topology), f"  gains: {gains_source} ({'certified' if certified else 'NOT certified'})",
            *(network_lines(network) if network is not None else ()),
            *(any_order_lines(any_order) if any_order is not None else ())]


def verification_text(v: Verification, topology: Topology, gains_source: str, certified: bool, network=None,
                      any_order=None) -> str:
    th = v.thresholds
    s = v.settings
    lines = [
        *_header(topology, gains_source, certified, network, any_order),
        f"  run: {s.duration:g} s, dt = {s.dt:g} s, seed {s.seed}, disturbance "
        f"{_disturbance_label(s)}, uncertainty ×{s.uncertainty:g}",
        f"  {impairments_text(v)}",
        f"  {integration_text(v.trajectories[0].integration)}",
        f"  evidence: {v.evidence}",
        f"  {'':26s}{'e_p (m)':>10s}{'e_v (m/s)':>11s}{'e_d':>11s}{'settle (s)':>12s}{'peak |u|':>10s}"
        f"{'min dist (m)':>14s}{'saturated':>11s}",
        f"  {'thresholds':26s}{'≤ ' + _fmt(th.e_p):>10s}{'≤ ' + _fmt(th.e_v):>11s}{'≤ ' + _fmt(th.e_d):>11s}"
        + ("" if th.saturation_fraction is None
           else f"{'':36s}{'≤ ' + _fmt(100 * th.saturation_fraction, 3) + ' %':>11s}"),
    ]
    lines += _model_rows(v)
    if v.worst is not None:
        lines.append(f"  worst signal found ({_signal_text(v.worst, topology)}, repeated):")
        lines += _model_rows(v.worst)
    lines += [f"  failed: {f}" for f in v.failures]
    lines.append("PASSED" if v.passed else "FAILED")
    return "\n".join(lines)


def _signal_text(w: Verification, topology: Topology) -> str:
    """The worst signal's pieces, from the schedule its runs flew (``G2 0.5 s → G1 0.5 s``)."""
    return " → ".join(f"{topology.modes[m].name} {d:g} s" for m, d in zip(w.schedule.sequence, w.schedule.dwell))


def _model_rows(v: Verification) -> list[str]:
    """The table's rows of each model: DESO, baseline, their ratio, peak |τ|."""
    th, lines = v.thresholds, []
    for r in v.models:
        for law, m in (("DESO (57)", r.deso), ("baseline (101)", r.baseline)):
            if m is None:
                continue
            lines.append(f"  {r.model + ' ' + law:26s}{_fmt(m.e_p):>10s}{_fmt(m.e_v):>11s}{_fmt(m.e_d):>11s}"
                         f"{_fmt(m.settling_time):>12s}{_fmt(m.peak_u):>10s}{_fmt(m.min_distance):>14s}"
                         f"{_fmt(100 * m.saturation_fraction, 3) + ' %':>11s}")
        if r.baseline_ratio is not None:
            lines.append(f"  {r.model + ' baseline ratio':26s}{_fmt(r.baseline_ratio, 3):>10s}"
                         f"  (≥ {th.baseline_ratio:g})")
        if r.deso.peak_tau is not None:
            limits = v.actuators.limits
            against = "" if limits is None else "  against ±[" + ", ".join(_fmt(x, 3) for x in limits) + "]"
            lines.append(f"  {r.model + ' peak |τ|':26s}" + ", ".join(_fmt(x) for x in r.deso.peak_tau)
                         + f"  (N, N, N, N m, N m){against}")
    return lines


def trajectories_npz(v: Verification, topology: Topology) -> bytes:
    """``verify --save``: every recorded array, keyed ``{model}_{law}_{name}``, plus names."""
    arrays: dict[str, np.ndarray] = {
        "followers": np.array(topology.followers),
        "mode_names": np.array([m.name for m in topology.modes]),
    }
    for tr in v.trajectories:
        key = f"{tr.model}_{tr.law}"
        for name in ("t", "mode", "p", "v", "d", "u", "x_hat", "nu", "tau", "tau_applied", "p0", "v0", "offsets"):
            value = getattr(tr, name)
            if value is not None:
                arrays[f"{key}_{name}"] = value
        arrays[f"{key}_saturated"] = tr.series.saturated
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def monte_carlo_document(mc, names=None) -> dict:
    """The ``monte_carlo`` section of ``verify --json`` (and of a sweep row); ``names``: the modes', for
    the worst signal's schedule (``order: any``)."""
    from ..certificate.anyorder import cyclic_document

    return plain({
        "runs": mc.runs, "passed": mc.passed, "pass_rate": mc.pass_rate, "ci95": list(mc.ci95),
        "min_pass_rate": mc.min_pass_rate, "quantiles": mc.quantiles(), "worst_seed": mc.worst.seed,
        "peak_force": mc.peak_force, "evidence": mc.evidence,
        "realisations": [{"seed": o.seed, "passed": o.passed, "e_p": o.e_p, "e_v": o.e_v, "e_d": o.e_d,
                          "uncertainty": o.uncertainty, "failures": list(o.failures)} for o in mc.outcomes],
        **({} if mc.worst_signal is None else {"worst_signal": {
            "schedule": cyclic_document(mc.worst_schedule, names),
            **monte_carlo_document(mc.worst_signal)}}),
    })


def _monte_carlo_lines(mc) -> list[str]:
    """Lines of the Monte-Carlo summary (before the worst run's table)."""
    lo, hi = mc.ci95
    q = mc.quantiles()
    lines = [f"  monte carlo: {mc.passed}/{mc.runs} runs passed, pass rate {100 * mc.pass_rate:.1f} % "
             f"(95 % Wilson interval {100 * lo:.1f}–{100 * hi:.1f} %), required ≥ {100 * mc.min_pass_rate:g} %",
             f"  evidence: {mc.evidence}",
             f"  {'':12s}{'median':>11s}{'p95':>11s}{'max':>11s}"]
    for key in q:
        lines.append(f"  {key:12s}" + "".join(f"{_fmt(q[key][s]):>11s}" for s in ("median", "p95", "max")))
    w = mc.worst
    lines.append(f"  worst run: seed {w.seed} (e_p {_fmt(w.e_p)} m{', failed' if not w.passed else ''}); "
                 f"replay it with --seed {w.seed} --runs 1")
    lines += [f"  seed {w.seed}: {f}" for f in w.failures if mc.table is None or w.seed != mc.table.settings.seed]
    if mc.worst_signal is not None:
        ws, q = mc.worst_signal, mc.worst_signal.quantiles()["e_p"]
        lines.append(f"  worst signal found, same seeds: {ws.passed}/{ws.runs} runs passed, pass rate "
                     f"{100 * ws.pass_rate:.1f} %; e_p median {_fmt(q['median'])}, p95 {_fmt(q['p95'])}, "
                     f"max {_fmt(q['max'])} m")
    return lines


def monte_carlo_text(mc, topology: Topology, gains_source: str, certified: bool, network=None, any_order=None) -> str:
    """``verify --runs N``: the summary, then the table of the worst run that did not break down."""
    lines = _header(topology, gains_source, certified, network, any_order) + _monte_carlo_lines(mc)
    if mc.table is not None:
        table = verification_text(mc.table, topology, gains_source, certified).splitlines()
        lines += [f"  worst run with a table (seed {mc.table.settings.seed}):"] + table[2:-1]
    return "\n".join(lines + ["PASSED" if mc.exit_code == 0 else "FAILED"])


def monte_carlo_verification_document(mc, gains_source: str, certified: bool, network=None, names=None) -> dict:
    """``verify --runs N --json``: the worst tabled run's document with ``monte_carlo`` added (``names``:
    the modes')."""
    doc = (verification_document(mc.table, gains_source, certified, network) if mc.table is not None else
           {"passed": False, "failures": list(mc.worst.failures),
            "gains": {"source": gains_source, "certified": certified}})
    if network is not None and mc.table is None:
        doc["certificate"] = plain({"network": network_document(network)})
    return {**doc, "monte_carlo": monte_carlo_document(mc, names)}
