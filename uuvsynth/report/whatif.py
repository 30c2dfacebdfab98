"""report — what ``uuvsynth whatif`` shows: every failure, ranked, for given gains or redesigned."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..io.output import fmt, plain, vec
from .analysis import describe_topology
from .certification import radius_text

if TYPE_CHECKING:
    from ..study.whatif import FailureResult, Redesign, WhatIf


SHOW_HOLDING = 10  # whatif text: every failure that breaks the certificate, then this many that hold


def _failure_document(r: FailureResult, w: WhatIf | Redesign) -> dict:
    mono = r.monodromy
    doc = {"failure": r.label,
           "losses": [{"kind": f.kind, "nodes": list(f.nodes), "mode": f.mode} for f in r.failures],
           "lambda0": r.lambda0, "assumption_holds": not r.unreachable, "unreachable": list(r.unreachable),
           "certified": r.certified, "decay": {"observer": r.decay_obs, "controller": r.decay_ctl},
           "monodromy": None if mono is None else {"rho_obs": mono.rho_obs, "rho_ctl": mono.rho_ctl},
           "margin": r.margin, "reasons": list(r.reasons)}
    if w.reading == "redesign":
        syn = r.synthesis
        doc["verdict"] = w.verdict(r)
        doc["gains"] = None if syn is None else {
            "design_lambda0": syn.lambda0, "L_s": syn.L_s, "K_s": syn.K_s,
            "max_abs_L_s": float(np.max(np.abs(syn.L_s))), "max_abs_K_s": float(np.max(np.abs(syn.K_s)))}
    return doc


def whatif_summary(w: WhatIf | Redesign) -> str:
    n, broken = len(w.singles), w.broken
    names = ", ".join(r.label for r in broken[:8]) + (f" and {len(broken) - 8} more" if len(broken) > 8 else "")
    if w.reading == "redesign":
        if not broken:
            return f"N-1 securable by redesign: {n}/{n} single failures have a certified design"
        return f"N-1 NOT securable by redesign: {len(broken)}/{n} single failures have no certified design: {names}"
    if not broken:
        return f"N-1 secure: {n}/{n} single failures keep the certificate"
    return f"N-1 NOT secure: {len(broken)}/{n} single failures break the certificate: {names}"


def _settings_document(s) -> dict:
    return {"alpha_o": s.alpha_o, "alpha_c": s.alpha_c, "gamma": s.gamma, "objective": s.objective,
            "formulation": s.formulation, "solver": s.solver, "tolerance": s.tolerance}


def whatif_document(w: WhatIf | Redesign, lambda0: float) -> dict:
    doc = {"topology": {"name": w.topology.name, "file": w.topology.source}, "reading": w.reading}
    if w.reading == "redesign":
        doc["design"] = {**_settings_document(w.settings), "syntheses": w.designs}
    else:
        g, dep = w.deployed.gains, w.deployed
        doc["gains"] = {"source": dep.source, "L_s": g.L_s, "K_s": g.K_s, "alpha_o": dep.alpha_o,
                        "alpha_c": dep.alpha_c}
    doc.update({"lambda0": lambda0, "secure": w.secure, "exit_code": w.exit_code, "summary": whatif_summary(w),
                "singles": [_failure_document(r, w) for r in w.singles]})
    if w.pairs is not None:
        doc["pairs"] = {"total": w.pairs_total, "evaluated": len(w.pairs), "sampled": len(w.pairs) < w.pairs_total,
                        "broken": sum(not r.certified for r in w.pairs),
                        "results": [_failure_document(r, w) for r in w.pairs]}
    return plain(doc)


def _failure_line(r: FailureResult, w: WhatIf | Redesign) -> str:
    from ..study.whatif import SAME_LAMBDA0
    redesign = w.reading == "redesign"
    tag = "ok    " if r.certified else "FAILS " if redesign else "BREAKS"
    head = f"    {tag}  {r.label:32s} λ0 {fmt(r.lambda0, 6):>10s}"
    if r.unreachable:
        who = ", ".join(r.unreachable[:6]) + (" …" if len(r.unreachable) > 6 else "")
        return f"{head}  leader no longer reaches {who}" + (": no gains can help" if redesign else "")
    if redesign and r.synthesis is None:
        return f"{head}  no design: {r.reasons[0]}"
    parts = []
    if redesign:
        syn = r.synthesis
        at = f" at λ0 {syn.lambda0:.6g}" if syn.lambda0 < r.lambda0 * (1 - SAME_LAMBDA0) else ""
        parts.append(f"redesigned{at}: max|L_s| {fmt(float(np.max(np.abs(syn.L_s))))}, "
                     f"max|K_s| {fmt(float(np.max(np.abs(syn.K_s))))}")
    if r.decay_obs is not None:
        parts.append(f"decay obs {fmt(r.decay_obs)}, ctl {fmt(r.decay_ctl)} 1/s")
    if r.monodromy is not None:
        parts.append(f"ρ {radius_text(r.monodromy.obs, '.3f')}/{radius_text(r.monodromy.ctl, '.3f')}")
    parts.append(f"margin {fmt(r.margin, 3)} 1/s")
    if redesign and not r.certified:
        parts.append(f"not certified: {r.reasons[0]}")
    return f"{head}  " + ", ".join(parts)


def _whatif_head(w: WhatIf | Redesign, lambda0: float) -> str:
    if w.reading == "redesign":
        s = w.settings
        return (f"  redesign: gains designed for each degraded topology (α_o = {s.alpha_o:g}, α_c = {s.alpha_c:g} 1/s, "
                f"γ = {s.gamma:g}, {s.objective}), {w.designs} syntheses for the distinct λ0; "
                f"λ0 = {lambda0:.6g} before any failure")
    g, dep = w.deployed.gains, w.deployed
    return (f"  gains: {dep.source}: L_s = {vec(g.L_s)}, K_s = {vec(g.K_s)} (α_o = {dep.alpha_o:g}, "
            f"α_c = {dep.alpha_c:g} 1/s); λ0 = {lambda0:.6g} before any failure")


def whatif_text(w: WhatIf | Redesign, lambda0: float) -> str:
    keeps = "have a certified design" if w.reading == "redesign" else "keep the certificate"
    lines = [describe_topology(w.topology), _whatif_head(w, lambda0),
             f"  {len(w.singles)} single failures (links of each mode, pins, vehicles), most severe first:"]
    holding = [r for r in w.singles if r.certified]
    lines += [_failure_line(r, w) for r in w.broken]
    lines += [_failure_line(r, w) for r in holding[:SHOW_HOLDING]]
    if len(holding) > SHOW_HOLDING:
        lines.append(f"    … and {len(holding) - SHOW_HOLDING} more that {keeps} (--json lists them all)")
    if w.pairs is not None:
        broken = [r for r in w.pairs if not r.certified]
        what = "all" if len(w.pairs) == w.pairs_total else f"a seeded sample of {len(w.pairs)} of {w.pairs_total}"
        verb = "have no certified design" if w.reading == "redesign" else "break the certificate"
        lines.append(f"  double failures ({what}): {len(broken)} {verb}" + (", most severe:" if broken else ""))
        lines += [_failure_line(r, w) for r in broken[:SHOW_HOLDING]]
    lines.append(whatif_summary(w))
    return "\n".join(lines)
