"""certificate — certificate of a design, recomputed in NumPy without trusting the solver (SPEC A7).

Checks, each kept with its value and limit:

1. ``P ≻ 0``, ``X ≻ 0`` and the balanced LMI matrices rebuilt from the returned numbers have largest
   eigenvalue ≤ −ε/2 (A7.1);
2–4. the certificate from the numbers (:mod:`uuvsynth.certificate.recertify`), which needs the gains only:
   per-eigenvalue decay rates of every mode (A7.2), Assumption 2 or 3 (A7.3), and for switching
   schedules the exact monodromy test or the all-orders bound (A7.4–A7.5, :mod:`uuvsynth.certificate.periodic`).

The verdict is the one :class:`~uuvsynth.certificate.verdict.Certificate` of deployed gains too, with
the LMI checks first and, when not certified, hints: what binds and what to try.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import SolverError
from ..graph.spectra import Analysis
from ..graph.topology import brief
from ..lmi.channel import lift
from ..lmi.synthesis import LmiResult, Synthesis, lmi_matrix
from .modal import reuse_factors
from .periodic import DwellMap, dwell_map
from .recertify import Deployed, certify_analysis
from .verdict import Certificate, Check, CheckKind, Hint

LIFT_TOL = 1e-6  # relative deviation allowed between the full-formulation gains and L_s ⊗ I_5


# --------------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------------


def _lmi_checks(r: LmiResult) -> list[Check]:
    label = f"{r.name} LMI {r.equation}"
    # The normalised, balanced LMI the solver saw: F(Y/λ₀; 1, γλ₀) (synthesis module docstring).
    F = lmi_matrix(r.Y / r.lambda0, r.A, r.S, 1.0, r.alpha, r.gamma * r.lambda0, r.scaling, r.block_scale)
    worst = float(np.linalg.eigvalsh((F + F.T) / 2)[-1])
    pd = float(np.linalg.eigvalsh(r.Y)[0])
    sym = "P" if r.name == "observer" else "X"
    return [
        Check(CheckKind.POSITIVE_DEFINITE, f"{sym} positive definite", pd, 0.0, pd > 0,
              f"smallest eigenvalue of {sym}"),
        Check(CheckKind.LMI_RESIDUAL, f"{label} residual", worst, -r.margin / 2, worst <= -r.margin / 2,
              "largest eigenvalue of the balanced LMI matrix rebuilt in NumPy"),
    ]


def _lift_checks(syn: Synthesis) -> list[Check]:
    if syn.settings.formulation != "full":
        return []
    out = []
    for name, full, chan in (("L", syn.L, syn.L_s[:, None]), ("K", syn.K, syn.K_s[None, :])):
        dev = float(np.linalg.norm(full - lift(chan)) / np.linalg.norm(full))
        out.append(Check(CheckKind.LIFT, f"full {name} equals {name}_s ⊗ I_5", dev, LIFT_TOL, dev <= LIFT_TOL,
                         "relative Frobenius deviation"))
    return out


def synthesis_checks(syn: Synthesis, source: str) -> tuple[list[Check], list[str]]:
    """The checks of a synthesis that do not depend on the topology: LMI residuals (A7.1) and the
    full formulation's lift; with the notes on inaccurate solves accepted.

    Raises
    ------
    SolverError
        An LMI came back ``optimal_inaccurate`` and its independent check failed (exit 3).
    """
    checks: list[Check] = []
    notes: list[str] = []
    for r in (syn.observer, syn.controller):
        lmi = _lmi_checks(r)
        if r.status != "optimal":
            if not all(c.passed for c in lmi):
                bad = next(c for c in lmi if not c.passed)
                raise SolverError(
                    f"{source}: {r.name} LMI {r.equation}: solver status '{r.status}' and the "
                    f"independent check fails ({bad.name} = {bad.value:.3g}, limit {bad.limit:.3g}); "
                    "tighten design.tolerance or change the solver"
                )
            notes.append(f"{r.name} LMI: solver status '{r.status}', accepted because the NumPy check passed")
        checks += lmi
    return checks + _lift_checks(syn), notes


def certify(analysis: Analysis, syn: Synthesis) -> Certificate:
    """Run every check of SPEC A7 on a synthesis, in NumPy.

    Raises
    ------
    SolverError
        An LMI came back ``optimal_inaccurate`` and its independent check failed (exit 3).
    """
    checks, notes = synthesis_checks(syn, analysis.topology.source)
    s = syn.settings
    with reuse_factors():  # the hint's dwell-time search reuses the certificate's eigendecompositions
        numbers = certify_analysis(analysis, Deployed(syn.gains, s.alpha_o, s.alpha_c, "design"))
        cert = numbers.with_checks(checks, notes)
        return replace(cert, hints=() if cert.certified else _hints(analysis, syn, list(cert.checks)))


DWELL_GRID = 200  # common dwell times a schedule's dwell-time map scans (coarse to fine) ...
DWELL_RANGE = (0.02, 4.0)  # ... from 0.02 s to 4 s or four times the longest dwell, whichever is longer (s) ...
HINT_BUDGET = 10.0  # ... within this many seconds (s); a search cut short says so
HINT_COMPONENTS = 4  # unreached components named per mode in a hint; more are summarised


def binding(analysis: Analysis) -> Hint:
    """Where λ0 comes from: its mode, component and value — what limits every gain; the links or pins
    that raise it are the follow-up."""
    mode = next(m for m in analysis.modes if m.name == analysis.lambda0_mode)
    comp = min((c for c in mode.components if c.lambda_min is not None), key=lambda c: c.lambda_min)
    shown = brief(comp.names)
    return Hint(f"the binding eigenvalue is λ0 = {analysis.lambda0:.6g} of mode {mode.name}, component {{{shown}}}",
                "suggest", (analysis.topology.source,))


def _unreached(mode) -> str | None:
    """The components a mode leaves unreached: all of a few; of many, count, largest and examples."""
    comps = [c for c in mode.components if not c.pinned]
    if not comps:
        return None
    def named(c):
        return "{" + brief(c.names) + "}"
    if len(comps) <= HINT_COMPONENTS:
        return f"in {mode.name} {', '.join(named(c) for c in comps)}"
    big = sorted(comps, key=lambda c: -c.size)
    return (f"in {mode.name} {len(comps):,} components of {sum(c.size for c in comps):,} followers, the largest "
            f"{named(big[0])}, others e.g. {', '.join(named(c) for c in big[1:3])}")


def dwell_grid(dwell) -> np.ndarray:
    """The common dwell times (s) a schedule's map scans, shape ``(DWELL_GRID,)``: ``DWELL_RANGE``,
    stretched to four times the schedule's longest ``dwell`` (s) so that its own dwells lie inside."""
    lo, hi = DWELL_RANGE
    return np.linspace(lo, max(hi, 4 * max(dwell)), DWELL_GRID)


def schedule_dwell_map(analysis: Analysis, L_s: np.ndarray, K_s: np.ndarray, budget: float = HINT_BUDGET) -> DwellMap:
    """The dwell-time map of the analysis's schedule on :func:`dwell_grid`, within ``budget`` seconds
    (coarse to fine: on large fleets a coarser map), for the gains ``L_s`` (3,) and ``K_s`` (2,)."""
    return dwell_map(analysis, L_s, K_s, dwell_grid(analysis.topology.schedule.dwell), budget=budget)


def dwell_hint(analysis: Analysis, syn: Synthesis, budget: float = HINT_BUDGET) -> str:
    """The stable common dwell times of a cyclic schedule, searched within ``budget`` seconds."""
    m = schedule_dwell_map(analysis, syn.L_s, syn.K_s, budget)
    grid = dwell_grid(analysis.topology.schedule.dwell)
    stable = ", ".join(f"[{a:.3g}, {b:.3g}] s" for a, b in m.stable) or f"none up to {grid[-1]:.3g} s"
    cut = "" if m.complete else (f"; search cut short by its {budget:g} s budget after {m.dwell.size} of "
                                 f"{m.requested} dwell times ({', '.join(f'{t:.3g}' for t in m.dwell[:8])}"
                                 f"{' …' if m.dwell.size > 8 else ''} s)")
    return f"stable common dwell times per mode: {stable}{cut}"


def _any_order_hint(analysis: Analysis, syn: Synthesis) -> Hint:
    """Not certified for every order: slower gains decay under more signals (design.for_any_order searches
    them), a shorter window admits fewer; the worst signal found is the follow-up."""
    return Hint("the gains are not certified for every signal the schedule admits: design.for_any_order searches "
                "gains for every order, and a shorter schedule.window admits fewer signals", "worst-order",
                (analysis.topology.source,))


def _hints(analysis: Analysis, syn: Synthesis, checks: list[Check]) -> tuple[Hint, ...]:
    out = []
    bad = [c for c in checks if not c.passed]
    if any(c.kind.decay for c in bad):
        out.append(binding(analysis))
    if any(c.kind is CheckKind.ANY_ORDER for c in bad):
        out.append(_any_order_hint(analysis, syn))
    monodromy = [c for c in bad if c.kind is CheckKind.MONODROMY]
    if monodromy:
        unreached = [u for u in map(_unreached, analysis.modes) if u]
        text = ("the leader does not reach every component in every mode — "
                + ("; ".join(unreached) or "no mode leaves one out")
                + " — so estimation errors there run open loop between the modes that reach them")
        if any(not c.computed for c in monodromy):
            out.append(Hint(text))
        else:
            out.append(Hint(f"{text}; {dwell_hint(analysis, syn)}", "dwell-map", (analysis.topology.source,)))
    return tuple(out)
