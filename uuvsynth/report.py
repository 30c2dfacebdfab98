"""Stage 9 — documents and text for people and pipelines: gains file (SPEC B4), summaries, JUnit.

Nothing here computes control quantities; it formats what the earlier stages returned. Files are
written atomically (temporary file in the same directory, then rename), so a failed run never
leaves a partial file behind.
"""

from __future__ import annotations

import importlib.metadata
import io
import json
import math
import os
import platform
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .certificate import Certificate, Design, DwellMap
from .config import Topology
from .yamlio import read_yaml
from .errors import ConfigError
from .spectra import Analysis
from .synthesis import Gains, LmiResult, lift
from .verification import RunMetrics, Verification

GAINS_SCHEMA = "uuvsynth/gains/1"


# --------------------------------------------------------------------------------------------------
# Plain data
# --------------------------------------------------------------------------------------------------


def plain(obj: Any) -> Any:
    """NumPy arrays and scalars to lists and floats; NaN and ±inf to None (valid JSON and YAML)."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def versions() -> dict[str, str]:
    """Versions of uuvsynth, Python and the numerical stack, recorded in every output."""
    out = {"python": platform.python_version()}
    for pkg in ("uuvsynth", "numpy", "scipy", "cvxpy", "clarabel"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def analysis_document(analysis: Analysis) -> dict:
    """Spectra with component node sets, λ0 and the assumption (``analyze --json``; gains file)."""
    top = analysis.topology
    a = analysis.assumption
    return {
        "topology": {"name": top.name, "file": top.source, "sha256": top.sha256},
        "kind": "switching" if top.switching else "fixed",
        "lambda0": analysis.lambda0,
        "lambda0_mode": analysis.lambda0_mode,
        "modes": {
            m.name: {
                "eigenvalues": m.eigenvalues,
                "lambda_min": m.lambda_min,
                "components": [
                    {"nodes": list(c.names), "pinned": c.pinned, "eigenvalues": c.eigenvalues}
                    for c in m.components
                ],
            }
            for m in analysis.modes
        },
        "assumption": {"name": a.name, "holds": a.holds, "lambda_min": a.lambda_min, "unreachable": list(a.unreachable)},
    }


def _lmi_document(r: LmiResult) -> dict:
    return {"status": r.status, "iterations": r.iterations, "solve_time_s": r.solve_time_s}


def certificate_document(cert: Certificate) -> dict:
    mono = cert.monodromy
    return {
        "certified": cert.certified,
        "reasons": list(cert.reasons),
        "checks": [
            {"name": c.name, "value": c.value, "limit": c.limit, "passed": c.passed, "detail": c.detail}
            for c in cert.checks
        ],
        "monodromy": None if mono is None else {
            "rho_obs": mono.rho_obs, "rho_ctl": mono.rho_ctl, "period": mono.period,
            "rate_obs": mono.rate_obs, "rate_ctl": mono.rate_ctl,
        },
        "notes": list(cert.notes),
    }


def gains_document(d: Design) -> dict:
    """The gains file of SPEC B4 (``design -o``; ``design --json`` prints the same)."""
    syn, s = d.synthesis, d.synthesis.settings
    analysis = analysis_document(d.analysis)
    obs, ctl = syn.observer, syn.controller
    status = "optimal" if obs.status == ctl.status == "optimal" else f"observer {obs.status}, controller {ctl.status}"
    return plain({
        "schema": GAINS_SCHEMA,
        "topology": analysis["topology"],
        "lambda0": d.analysis.lambda0,
        "lambda0_mode": d.analysis.lambda0_mode,
        "modes": analysis["modes"],
        "design": {
            "observer_decay": s.observer_decay, "controller_decay": s.controller_decay, "gamma": s.gamma,
            "paper_strict": s.paper_strict, "alpha_o": s.alpha_o, "alpha_c": s.alpha_c,
            "objective": s.objective, "formulation": s.formulation, "solver": s.solver,
            "tolerance": s.tolerance, "margin": s.margin,
        },
        "observer": {"equation": obs.equation, "P": obs.Y, "L_s": syn.L_s, "L": syn.L,
                     "scaling": obs.scaling, "block_scale": obs.block_scale},
        "controller": {"equation": ctl.equation, "X": ctl.Y, "K_s": syn.K_s, "K": syn.K,
                       "scaling": ctl.scaling, "block_scale": ctl.block_scale},
        "baseline": {"equation": "(101)/(102)", "K_s": syn.baseline_K_s, "K": lift(syn.baseline_K_s[None, :])},
        "certificate": certificate_document(d.certificate),
        "solver": {
            "name": s.solver, "status": status,
            "iterations": obs.iterations + ctl.iterations,
            "solve_time_s": obs.solve_time_s + ctl.solve_time_s,
            "observer": _lmi_document(obs), "controller": _lmi_document(ctl),
        },
        "versions": versions(),
    })


def dwell_map_document(m: DwellMap) -> dict:
    return plain({"dwell": m.dwell, "rho_obs": m.rho_obs, "rho_ctl": m.rho_ctl,
                  "stable": [list(iv) for iv in m.stable]})


# --------------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------------


def dumps(doc: Any, path: str | Path | None = None) -> str:
    """JSON when ``path`` ends in ``.json`` (or is None), else YAML."""
    if path is None or str(path).endswith(".json"):
        return json.dumps(plain(doc), indent=2, allow_nan=False) + "\n"
    return yaml.safe_dump(plain(doc), sort_keys=False, default_flow_style=None, width=120, allow_unicode=True)


def write_atomic(path: str | Path, text: str | bytes) -> None:
    """Write a file so that readers see either the old file or the whole new one, never a part."""
    path = Path(path)
    data = text.encode() if isinstance(text, str) else text
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write here ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class GainsFile:
    """Gains read back from a gains file, for ``verify --gains``.

    Attributes
    ----------
    gains : Gains
    certified : bool
        The certificate's verdict recorded in the file.
    source : str
    """

    gains: Gains
    certified: bool
    source: str


def load_gains(path: str | Path, topology: Topology) -> GainsFile:
    """Read a gains file and check it was designed for ``topology`` (same file hash).

    Raises
    ------
    ConfigError
        Unreadable, not a gains file, or designed for another topology file.
    """
    doc, _ = read_yaml(path)  # YAML is a superset of JSON
    src = str(path)

    def get(*keys: str) -> Any:
        node = doc
        for k in keys:
            if not isinstance(node, dict) or k not in node:
                raise ConfigError(f"{src}: {'.'.join(keys)}: missing; write the file with `uuvsynth design`")
            node = node[k]
        return node

    if get("schema") != GAINS_SCHEMA:
        raise ConfigError(f"{src}: schema: expected {GAINS_SCHEMA!r}; write the file with `uuvsynth design`")
    if get("topology", "sha256") != topology.sha256:
        raise ConfigError(
            f"{src}: topology.sha256: the gains were designed for another version of the topology "
            f"than {topology.source}; run `uuvsynth design {topology.source}` again"
        )
    try:
        arrays = [np.asarray(get(*k), dtype=float) for k in (("observer", "L_s"), ("controller", "K_s"), ("baseline", "K_s"))]
    except (TypeError, ValueError):
        raise ConfigError(f"{src}: observer.L_s / controller.K_s: expected lists of numbers") from None
    shapes = [(3,), (2,), (2,)]
    if any(a.shape != s or not np.all(np.isfinite(a)) for a, s in zip(arrays, shapes)):
        raise ConfigError(f"{src}: observer.L_s / controller.K_s: expected 3 and 2 finite numbers")
    return GainsFile(Gains(*arrays), bool(get("certificate", "certified")), src)


# --------------------------------------------------------------------------------------------------
# Human-readable text
# --------------------------------------------------------------------------------------------------


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in np.asarray(v).ravel()) + "]"


def describe_topology(top: Topology) -> str:
    kind = "fixed topology" if top.schedule is None else (
        f"switching set of {len(top.modes)} modes, {top.schedule.order} schedule "
        f"{' → '.join(top.modes[k].name for k in top.schedule.sequence)}, period {top.schedule.period:g} s"
    )
    return f"{top.name} ({top.source}): {top.n_followers} followers, {kind}"


def analysis_text(analysis: Analysis) -> str:
    lines = [describe_topology(analysis.topology)]
    for m in analysis.modes:
        lam = "none" if m.lambda_min is None else f"{m.lambda_min:.6f}"
        lines.append(f"  mode {m.name}: spec(H) = {_vec(m.eigenvalues)}   λ_min = {lam}")
        for c in m.components:
            tag = "pinned" if c.pinned else "NOT pinned (eigenvalue 0)"
            lines.append(f"    component {{{', '.join(c.names)}}}: {tag}, eigenvalues {_vec(c.eigenvalues)}")
    sym = "λ_min(H)" if analysis.topology.schedule is None else "λ̄"
    lines.append(f"  {sym} = {analysis.lambda0:.6f} (mode {analysis.lambda0_mode})")
    a = analysis.assumption
    verdict = "holds" if a.holds else f"FAILS: unreachable {', '.join(a.unreachable)}"
    lines.append(f"  {a.name}: {verdict} (smallest eigenvalue {a.lambda_min:.6g})")
    return "\n".join(lines)


def dwell_map_text(m: DwellMap) -> str:
    lines = ["  dwell-time map (common dwell τ per entry of the cyclic sequence):",
             "      τ (s)     ρ_obs      ρ_ctl"]
    step = max(1, m.dwell.size // 25)
    for k in range(0, m.dwell.size, step):
        flag = "" if m.rho_obs[k] < 1 and m.rho_ctl[k] < 1 else "   unstable"
        lines.append(f"    {m.dwell[k]:8.4g}  {m.rho_obs[k]:9.4g}  {m.rho_ctl[k]:9.4g}{flag}")
    stable = ", ".join(f"[{a:.4g}, {b:.4g}] s" for a, b in m.stable) or "none on this grid"
    lines.append(f"  stable dwell times: {stable}")
    return "\n".join(lines)


def design_text(d: Design, output: str | None = None) -> str:
    syn, s, cert = d.synthesis, d.synthesis.settings, d.certificate
    sym = "λ_min(H)" if d.analysis.topology.schedule is None else "λ̄"
    lines = [
        describe_topology(d.analysis.topology),
        f"  {sym} = {d.analysis.lambda0:.6f} (mode {d.analysis.lambda0_mode})",
        f"  observer {syn.observer.equation}:   L_s = {_vec(syn.L_s)}   (decay α_o = {s.alpha_o:g} 1/s)",
        f"  controller {syn.controller.equation}: K_s = {_vec(syn.K_s)}   (decay α_c = {s.alpha_c:g} 1/s)",
        f"  γ = {s.gamma:g}, objective {s.objective}, formulation {s.formulation}, {s.solver} "
        f"tolerance {s.tolerance:g}, margin ε = {s.margin:g}",
    ]
    for c in cert.checks:
        if c.name.startswith(("observer decay", "controller decay")):
            lines.append(f"  {'ok  ' if c.passed else 'FAIL'} {c.name}: max Re eig = {c.value:.5g} (limit {c.limit:g})")
    if cert.monodromy is not None:
        mo = cert.monodromy
        lines.append(f"  monodromy over {mo.period:g} s: ρ_obs = {mo.rho_obs:.4f}, ρ_ctl = {mo.rho_ctl:.4f} "
                     f"(rates {mo.rate_obs:.4g}, {mo.rate_ctl:.4g} 1/s)")
    lines += [f"  note: {n}" for n in cert.notes]
    passed = sum(c.passed for c in cert.checks)
    lines.append(f"  checks: {passed}/{len(cert.checks)} passed")
    lines += [f"  not certified: {r}" for r in cert.reasons]
    verdict = "CERTIFIED" if cert.certified else "NOT CERTIFIED"
    lines.append(f"{verdict}" + (f" — gains written to {output}" if output else ""))
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------------
# Batch report (owns the exit code)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Outcome:
    """What happened to one file: its exit code (SPEC B3) and, when it got that far, the design."""

    file: str
    exit_code: int
    reasons: tuple[str, ...] = ()
    design: Design | None = None
    seconds: float = 0.0

    @property
    def certified(self) -> bool:
        return self.exit_code == 0


@dataclass
class Report:
    """Outcomes of a batch; the worst exit code is the run's (Black's ``Report`` pattern)."""

    outcomes: list[Outcome] = field(default_factory=list)

    def add(self, outcome: Outcome) -> None:
        self.outcomes.append(outcome)

    @property
    def exit_code(self) -> int:
        return max((o.exit_code for o in self.outcomes), default=0)

    def line(self, o: Outcome) -> str:
        if o.exit_code == 0:
            d = o.design
            mono = d.certificate.monodromy
            rho = f"  ρ_obs = {mono.rho_obs:.4f}  ρ_ctl = {mono.rho_ctl:.4f}" if mono else ""
            return f"PASS   {o.file}  λ0 = {d.analysis.lambda0:.6f}{rho}"
        if o.exit_code == 1:
            return f"FAIL   {o.file}  {'; '.join(o.reasons)}"
        return f"ERROR  {'; '.join(o.reasons)} (exit {o.exit_code})"  # the message names the file

    def summary(self) -> str:
        n = len(self.outcomes)
        ok = sum(o.exit_code == 0 for o in self.outcomes)
        bad = sum(o.exit_code == 1 for o in self.outcomes)
        return f"{n} file{'s' if n != 1 else ''}: {ok} certified, {bad} not certified, {n - ok - bad} errors"

    def json_document(self) -> list[dict]:
        return [{"file": o.file, "certified": o.certified, "exit_code": o.exit_code, "reasons": list(o.reasons)}
                for o in self.outcomes]

    def junit(self) -> bytes:
        """JUnit XML: one test case per file; not certified is a failure, exit 2–4 an error."""
        failures = sum(o.exit_code == 1 for o in self.outcomes)
        errors = sum(o.exit_code > 1 for o in self.outcomes)
        suite = ET.Element("testsuite", name="uuvsynth certify", tests=str(len(self.outcomes)),
                           failures=str(failures), errors=str(errors),
                           time=f"{sum(o.seconds for o in self.outcomes):.3f}")
        for o in self.outcomes:
            case = ET.SubElement(suite, "testcase", classname="uuvsynth.certify", name=o.file, time=f"{o.seconds:.3f}")
            if o.exit_code == 1:
                ET.SubElement(case, "failure", message="not certified").text = "\n".join(o.reasons)
            elif o.exit_code > 1:
                ET.SubElement(case, "error", message=f"exit code {o.exit_code}").text = "\n".join(o.reasons)
        return ET.tostring(suite, encoding="utf-8", xml_declaration=True) + b"\n"


# --------------------------------------------------------------------------------------------------
# Verification
# --------------------------------------------------------------------------------------------------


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
        "comms": {"rate": s.comms.rate, "delay": s.comms.delay, "loss": s.comms.loss},
        "actuators": {"source": act.source, "limits": act.limits, "time_constant": act.time_constant,
                      "accel_limit": act.accel_limit, "deso_input": act.deso_input},
    }


def verification_document(v: Verification, gains_source: str, certified: bool) -> dict:
    """``verify --json`` (SPEC B4), with the impairments that were simulated."""
    models = {}
    for r in v.models:
        entry = {"deso": _metrics_document(r.deso, v.actuators.limits)}
        if r.baseline is not None:
            entry["baseline"] = _metrics_document(r.baseline, v.actuators.limits)
            entry["baseline_ratio"] = r.baseline_ratio
        models[r.model] = entry
    th = v.thresholds
    s = v.settings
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
    })


def integration_document(i) -> dict:
    return {"method": i.plan.method, "dt": i.plan.dt, "step": i.plan.h, "fastest_rate": i.plan.fastest_rate,
            "h_mu": i.plan.stiffness, "steps": i.steps, "error_estimate": i.error_estimate}


def integration_text(i) -> str:
    p = i.plan
    how = "RK4 at the grid step" if p.method == "rk4" else "RK4, step from the closed-loop spectrum"
    return (f"integration: {how}, h = {p.h:g} s (|h μ| = {p.stiffness:.3g}, μ = {p.fastest_rate:.4g} 1/s), "
            f"{i.steps} steps, local error estimate {i.error_estimate:.2g}")


def _disturbance_label(s) -> str:
    return s.disturbance if isinstance(s.disturbance, str) else "custom"


def _fmt(x: float | None, digits: int = 4) -> str:
    return "—" if x is None else (f"{x:.{digits}g}" if math.isfinite(x) else "inf")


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
        parts.append(f"comms {rate}, delay {cm.delay:g} s, loss {100 * cm.loss:g} %")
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


def verification_text(v: Verification, topology: Topology, gains_source: str, certified: bool) -> str:
    th = v.thresholds
    s = v.settings
    lines = [
        describe_topology(topology),
        f"  gains: {gains_source} ({'certified' if certified else 'NOT certified'})",
        f"  run: {s.duration:g} s, dt = {s.dt:g} s, seed {s.seed}, disturbance "
        f"{_disturbance_label(s)}, uncertainty ×{s.uncertainty:g}",
        f"  {impairments_text(v)}",
        f"  {integration_text(v.trajectories[0].integration)}",
        f"  evidence: {v.evidence}",
        f"  {'':26s}{'e_p (m)':>10s}{'e_v (m/s)':>11s}{'e_d':>9s}{'settle (s)':>12s}{'peak |u|':>10s}"
        f"{'min dist (m)':>14s}{'saturated':>11s}",
        f"  {'thresholds':26s}{'≤ ' + _fmt(th.e_p):>10s}{'≤ ' + _fmt(th.e_v):>11s}{'≤ ' + _fmt(th.e_d):>9s}"
        + ("" if th.saturation_fraction is None else f"{'':36s}{'≤ ' + _fmt(100 * th.saturation_fraction, 3) + ' %':>11s}"),
    ]
    for r in v.models:
        for law, m in (("DESO (57)", r.deso), ("baseline (101)", r.baseline)):
            if m is None:
                continue
            lines.append(f"  {r.model + ' ' + law:26s}{_fmt(m.e_p):>10s}{_fmt(m.e_v):>11s}{_fmt(m.e_d):>9s}"
                         f"{_fmt(m.settling_time):>12s}{_fmt(m.peak_u):>10s}{_fmt(m.min_distance):>14s}"
                         f"{_fmt(100 * m.saturation_fraction, 3) + ' %':>11s}")
        if r.baseline_ratio is not None:
            lines.append(f"  {r.model + ' baseline ratio':26s}{_fmt(r.baseline_ratio, 3):>10s}  (≥ {th.baseline_ratio:g})")
        if r.deso.peak_tau is not None:
            limits = v.actuators.limits
            against = "" if limits is None else "  against ±[" + ", ".join(_fmt(x, 3) for x in limits) + "]"
            lines.append(f"  {r.model + ' peak |τ|':26s}" + ", ".join(_fmt(x) for x in r.deso.peak_tau)
                         + f"  (N, N, N, N m, N m){against}")
    lines += [f"  failed: {f}" for f in v.failures]
    lines.append("PASSED" if v.passed else "FAILED")
    return "\n".join(lines)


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
