"""report — what ``uuvsynth analyze`` shows: spectra per mode, the dwell-time map, suggested links.

Documents (``--json``, and the topology head of every gains file) and text. A mode of more than
``LIST_LIMIT`` followers is summarised in both.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..graph.topology import brief
from ..io.output import plain, vec

if TYPE_CHECKING:
    from ..certificate.periodic import DwellMap
    from ..graph.spectra import Analysis, ModeSpectrum
    from ..io.config import Topology


LIST_LIMIT = 100  # followers: modes with more are summarised in documents and text (see README)
SHOWN_COMPONENTS = 10  # the largest components of a summarised mode, each with its extremes
SHOWN_NAMES = 100  # unreached followers named in a summary


def _listed(m: ModeSpectrum, full: bool) -> bool:
    return m.eigenvalues is not None and (full or m.size <= LIST_LIMIT)


def _unreached(m: ModeSpectrum) -> list[str]:
    return [name for c in m.components if not c.pinned for name in c.names]


def _mode_document(m: ModeSpectrum, full: bool) -> dict:
    doc = {"followers": m.size, "lambda_min": m.lambda_min, "lambda_max": m.lambda_max}
    if _listed(m, full):
        doc["eigenvalues"] = m.eigenvalues
        doc["components"] = [{"nodes": list(c.names), "pinned": c.pinned, "eigenvalues": c.eigenvalues}
                             for c in m.components]
        return doc
    largest = sorted(m.components, key=lambda c: -c.size)[:SHOWN_COMPONENTS]
    sizes: dict[int, int] = {}
    for c in m.components:
        sizes[c.size] = sizes.get(c.size, 0) + 1
    unreached = _unreached(m)
    doc.update({
        "eigenvalues": None,  # summarised: the whole spectrum with `uuvsynth analyze --full-spectrum --json`
        "positive": m.count, "zeros": m.zero_count,
        "components": [{"size": c.size, "pinned": c.pinned, "lambda_min": c.lambda_min, "lambda_max": c.lambda_max,
                        "first": c.names[0]} for c in largest],
        "component_sizes": {str(k): v for k, v in sorted(sizes.items(), reverse=True)},
        "unreached": unreached[:SHOWN_NAMES], "unreached_count": len(unreached),
    })
    return doc


def analysis_document(analysis: Analysis, full: bool = False) -> dict:
    """Spectra with component node sets, λ0 and the assumption (``analyze --json``; gains file).

    A mode of more than ``LIST_LIMIT`` followers (or whose spectrum was not listed) is summarised:
    its extremes, its largest components, the count of components of each size and the followers
    the leader does not reach; ``full`` lists every mode whose spectrum is known.
    """
    top = analysis.topology
    a = analysis.assumption
    topology = {"name": top.name, "file": top.source, "sha256": top.sha256}
    if top.generator is not None:
        topology["generator"] = top.generator
    return {
        "topology": topology,
        "kind": "switching" if top.switching else "fixed",
        "lambda0": analysis.lambda0,
        "lambda0_mode": analysis.lambda0_mode,
        "modes": {m.name: _mode_document(m, full) for m in analysis.modes},
        "assumption": {"name": a.name, "holds": a.holds, "lambda_min": a.lambda_min,
                       "unreachable": list(a.unreachable[:SHOWN_NAMES]), "unreachable_count": len(a.unreachable)},
    }


def dwell_map_document(m: DwellMap) -> dict:
    return plain({"dwell": m.dwell, "rho_obs": m.rho_obs, "rho_ctl": m.rho_ctl,
                  "stable": [list(iv) for iv in m.stable]})


def describe_topology(top: Topology) -> str:
    s = top.schedule
    if s is None:
        kind = "fixed topology"
    elif s.order == "any":
        kind = (f"switching set of {len(top.modes)} modes, every admissible order of "
                f"{', '.join(top.modes[k].name for k in s.sequence)}: dwell {dwell_text(s)}, window {s.window:g} s"
                + (", follows restricted" if s.follows is not None else ""))
    else:
        kind = (f"switching set of {len(top.modes)} modes, {s.order} schedule "
                f"{' → '.join(top.modes[k].name for k in s.sequence)}, period {s.period:g} s")
    return f"{top.name} ({top.source}): {top.n_followers} followers, {kind}"


def dwell_text(s) -> str:
    """``order: any``'s dwells in words: ``0.5 s``, ``0.5 or 1 s``, ``0.3 to 0.7 s``."""
    if s.dwell_range:
        return f"{s.dwell[0]:g} to {s.dwell[1]:g} s"
    return " or ".join(f"{d:g}" for d in s.dwell) + " s"


def _mode_text(m: ModeSpectrum, full: bool) -> list[str]:
    lam = "none" if m.lambda_min is None else f"{m.lambda_min:.6f}"
    if _listed(m, full):
        lines = [f"  mode {m.name}: spec(H) = {vec(m.eigenvalues)}   λ_min = {lam}"]
        for c in m.components:
            tag = "pinned" if c.pinned else "NOT pinned (eigenvalue 0)"
            lines.append(f"    component {{{', '.join(c.names)}}}: {tag}, eigenvalues {vec(c.eigenvalues)}")
        return lines
    sizes: dict[int, int] = {}
    for c in m.components:
        sizes[c.size] = sizes.get(c.size, 0) + 1
    shown = ", ".join(f"{count:,} of {size:,}" for size, count in sorted(sizes.items(), reverse=True)[:6])
    more = ", …" if len(sizes) > 6 else ""
    lines = [f"  mode {m.name}: {m.size:,} followers, λ_min = {lam}, λ_max = {m.lambda_max:.6g}; "
             f"{len(m.components):,} component{'s' if len(m.components) > 1 else ''} ({shown}{more} followers)"]
    unreached = _unreached(m)
    if unreached:
        lines.append(f"    NOT pinned (eigenvalue 0): {m.zero_count:,} components, followers {brief(unreached, 20)}")
    return lines


def analysis_text(analysis: Analysis, full: bool = False) -> str:
    """What ``uuvsynth analyze`` prints: every eigenvalue of small modes, a summary of large ones."""
    lines = [describe_topology(analysis.topology)]
    for m in analysis.modes:
        lines += _mode_text(m, full)
    if not all(_listed(m, full) for m in analysis.modes):
        lines.append(f"  (modes of more than {LIST_LIMIT} followers are summarised; "
                     "`uuvsynth analyze --full-spectrum` lists every eigenvalue)")
    sym = "λ_min(H)" if analysis.topology.schedule is None else "λ̄"
    lines.append(f"  {sym} = {analysis.lambda0:.6f} (mode {analysis.lambda0_mode})")
    a = analysis.assumption
    failure = a.window or f"unreachable {brief(a.unreachable, 20)}"
    verdict = "holds" if a.holds else f"FAILS: {failure}"
    lines.append(f"  {a.name}: {verdict} (smallest eigenvalue {a.lambda_min:.6g})")
    return "\n".join(lines)


def _rho(x: float) -> str:
    """A dwell map's ρ in 9 characters: the number, or ``—`` where it was not resolved (or not computed)."""
    return f"{x:9.4g}" if math.isfinite(x) else f"{'—':>9}"


def dwell_map_text(m: DwellMap) -> str:
    lines = ["  dwell-time map (common dwell τ per entry of the cyclic sequence):",
             "      τ (s)     ρ_obs      ρ_ctl"]
    step = max(1, m.dwell.size // 25)
    for k in range(0, m.dwell.size, step):
        obs, ctl = m.rho_obs[k], m.rho_ctl[k]
        flag = "" if obs < 1 and ctl < 1 else "   unstable" if obs >= 1 or ctl >= 1 else "   not resolved"
        lines.append(f"    {m.dwell[k]:8.4g}  {_rho(obs)}  {_rho(ctl)}{flag}")
    stable = ", ".join(f"[{a:.4g}, {b:.4g}] s" for a, b in m.stable) or "none on this grid"
    lines.append(f"  stable dwell times: {stable}")
    return "\n".join(lines)


def suggestions_document(suggestions) -> list[dict]:
    return plain([{"mode": s.mode, "kind": s.kind, "nodes": list(s.nodes), "lambda_min_before": s.before,
                   "lambda_min_after": s.after, "first_order_estimate": s.estimate} for s in suggestions])


def _lambda0_with(analysis: Analysis, suggestions) -> float:
    """λ0 once every suggestion is added: each mode's λ_min after its last one."""
    final = {mode.name: mode.lambda_min for mode in analysis.modes}
    for s in suggestions:
        final[s.mode] = s.after
    return min((x for x in final.values() if x is not None), default=float("nan"))


def suggestions_text(suggestions, analysis: Analysis, count: int) -> str:
    """``analyze --suggest K``: each suggestion with λ_min before and after, and λ0 with all of them."""
    if not suggestions:
        return f"  --suggest {count}: no added link or pin raises λ_min of any mode"
    lines = [f"  --suggest {count}: links or pins that raise λ_min most (greedy, each recomputed):"]
    for s in suggestions:
        lines.append(f"    mode {s.mode}: add {s.label:24s} λ_min {s.before:.6g} → {s.after:.6g} "
                     f"(first-order estimate +{s.estimate:.3g}, actual +{s.after - s.before:.3g})")
    lines.append(f"  λ0 with every suggestion: {analysis.lambda0:.6g} → {_lambda0_with(analysis, suggestions):.6g}")
    return "\n".join(lines)
