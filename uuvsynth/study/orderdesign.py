"""study — design for every order: gains certified for every signal ``order: any`` admits (``design.for_any_order``).

The idealised LMIs place the poles left of −α at λ₀; under switching the modes that leave followers
unreached let fast estimates run open loop, and the default gains diverge on some admissible
signals (SPEC A7.6). This stage searches the families of the network search
(:mod:`uuvsynth.study.netdesign`) for gains whose any-order certificate
(:mod:`uuvsynth.certificate.anyorder`) proves the least worst-case growth rate:

* pole placement at λ₀: a triple observer pole at −a, a double controller pole at −c,
  ``L_s = [3a, 3a², a³]/λ₀``, ``K_s = [−c², −2c]/λ₀`` (Hurwitz at every λ ≥ λ₀: the module docstring of
  netdesign derives it);
* the LMI family: the file's own ``design:`` and the netdesign decay rates ``(α_o, α_c)`` at the file's
  γ and at netdesign's small γ.

The estimation error (59) depends on the observer gain alone and the tracking errors on ``K_s`` alone,
so each gain is chosen on its own, as the one of least proven upper bound. Candidates are taken in the
order of their lower bound (a periodic admissible signal's rate, found cheaply); once the best upper
bound is at or below the next candidate's lower bound, no candidate left can beat it, and the rest
are ``pruned``. The chosen pair is then certified as ``design`` certifies gains (every check, the
any-order certificate included), with the decay rates it achieves at every eigenvalue. The budget
(``design.budget``, s) stops the search earlier, and the result says so.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..certificate.network import network_certificate
from ..certificate.recertify import Deployed, certify_analysis
from ..certificate.verdict import add_network
from ..errors import ConfigError, InfeasibleError, SolverError
from ..lmi.channel import Gains, controller_decay, controller_parts, observer_decay, observer_parts
from .netdesign import CONTROLLER_POLES, LMI_DECAYS, LMI_GAMMA, OBSERVER_POLES, NotCertifiedError, pole_gains

PARTS = ("observer", "controller")


@dataclass(frozen=True)
class OrderCandidate:
    """One gain of the search: ``part`` ``observer`` (L_s) or ``controller`` (K_s), its family
    (``poles``: ``params`` the pole; ``lmi``: α_o, α_c, γ), and its any-order bounds (1/s).
    ``status``: ``chosen``, ``ok``, ``not certified`` (upper ≥ 0), ``pruned`` (its lower bound is at or
    above the best upper bound), ``budget`` (not bounded: the budget was spent)."""

    part: str
    family: str
    params: dict
    gain: np.ndarray
    lower: float
    upper: float | None = None
    status: str = "ok"


@dataclass(frozen=True)
class OrderDesign:
    """The outcome of the search: every candidate, the chosen observer and controller gains, and the
    certificate of the pair.

    Attributes
    ----------
    analysis : Analysis
    candidates : tuple of OrderCandidate
    observer, controller : OrderCandidate or None
    certificate : Certificate or None
    complete : bool
        False when the budget stopped the search.
    seconds, budget : float
    reason : str or None
        When nothing is certified: the binding part and how close the search got.
    """

    analysis: object
    candidates: tuple[OrderCandidate, ...]
    observer: OrderCandidate | None
    controller: OrderCandidate | None
    certificate: object
    complete: bool
    seconds: float
    budget: float
    reason: str | None = None

    @property
    def gains(self) -> Gains:
        K = self.controller.gain
        return Gains(self.observer.gain, K, K)

    def deployed(self, source: str = "design.for_any_order") -> Deployed:
        """The chosen gains with the decay rates they achieve at every eigenvalue (what they are certified for)."""
        ao, ac = achieved_decays(self.analysis, self.gains)
        return Deployed(self.gains, ao, ac, source)

    @property
    def exit_code(self) -> int:
        return 0 if self.certificate is not None and self.certificate.certified else 1


def achieved_decays(analysis, gains: Gains) -> tuple[float, float]:
    """The least decays (1/s) of the observer and controller blocks over every mode's positive eigenvalues."""
    lam = np.concatenate([m.positive for m in analysis.modes if m.positive is not None and m.positive.size])
    return float(observer_decay(gains.L_s, lam).min()), float(controller_decay(gains.K_s, lam).min())


def _candidates(topology, analysis) -> list[tuple[str, str, dict, np.ndarray]]:
    """``(part, family, params, gain)`` of every candidate gain (module docstring)."""
    from ..lmi.synthesis import synthesize

    lam0 = analysis.lambda0
    out = [("observer", "poles", {"observer_pole": a}, pole_gains(a, 1.0, lam0).L_s) for a in OBSERVER_POLES]
    out += [("controller", "poles", {"controller_pole": c}, pole_gains(1.0, c, lam0).K_s) for c in CONTROLLER_POLES]
    settings = [topology.design] + [replace(topology.design, paper_strict=False, observer_decay=ao,
                                            controller_decay=ac, gamma=g)
                                    for g in (topology.design.gamma, LMI_GAMMA) for ao, ac in LMI_DECAYS]
    for s in dict.fromkeys(settings):
        try:
            syn = synthesize(lam0, s, switching=True)
        except (InfeasibleError, SolverError):
            continue
        params = {"alpha_o": s.alpha_o, "alpha_c": s.alpha_c, "gamma": s.gamma}
        out += [("observer", "lmi", params, syn.L_s), ("controller", "lmi", params, syn.K_s)]
    return out


def design_for_any_order(topology, analysis=None, *, budget: float | None = None) -> OrderDesign:
    """Search the gains of least proven worst-case rate over every admissible order (module docstring).

    Raises
    ------
    ConfigError
        The schedule is not ``order: any``, or a negative budget.
    """
    from ..certificate.anyorder import PRECISION, System
    from ..graph.signals import admissible
    from ..graph.spectra import analyze, check_assumptions
    from ..graph.topology import union_graph

    sched = topology.schedule
    if sched is None or sched.order != "any":
        raise ConfigError(f"{topology.source}: design.for_any_order: the schedule is not order: any; declare the "
                          "admissible signals (order: any, dwell, window), or drop for_any_order")
    budget = topology.design.budget if budget is None else budget
    if budget < 0:
        raise ConfigError(f"{topology.source}: budget: must be >= 0 seconds, got {budget:g}")
    start = time.perf_counter()
    deadline = start + budget
    if analysis is None:
        analysis = analyze(topology)
        check_assumptions(analysis)
    automaton = admissible(analysis.graphs, sched)
    components = [c.nodes for c in union_graph([analysis.graphs[m] for m in sched.sequence]).components]
    found = []  # (candidate, its error system), lower bounds first: they order the search
    for part, family, params, gain in _candidates(topology, analysis):
        A, G = observer_parts(gain) if part == "observer" else controller_parts(gain)
        system = System.of_error(analysis.graphs, automaton, components, A, G)
        w = system.lower(deadline)
        found.append((OrderCandidate(part, family, params, gain, w.rate if w is not None else -math.inf), system))
    complete, chosen, out = True, {}, []
    for part in PARTS:
        best = None
        for cand, system in sorted((f for f in found if f[0].part == part), key=lambda f: f[0].lower):
            if best is not None and cand.lower >= best.upper:
                out.append(replace(cand, status="pruned"))
                continue
            if time.perf_counter() > deadline:
                complete = False
                out.append(replace(cand, status="budget"))
                continue
            upper, _ = system.upper(cand.lower, deadline, PRECISION)
            cand = replace(cand, upper=upper, status="ok" if upper is not None and upper < 0 else "not certified")
            if cand.status == "ok" and (best is None or upper < best.upper):
                best = cand
            out.append(cand)
        if best is not None:
            out = [replace(c, status="chosen") if c is best else c for c in out]
            chosen[part] = replace(best, status="chosen")
    seconds = time.perf_counter() - start
    if len(chosen) < len(PARTS):
        return OrderDesign(analysis, tuple(out), chosen.get("observer"), chosen.get("controller"), None, complete,
                           seconds, budget, _binding(topology, out, chosen, complete))
    d = OrderDesign(analysis, tuple(out), chosen["observer"], chosen["controller"], None, complete, seconds, budget)
    net = network_certificate(topology, analysis.graphs, d.gains)
    cert = add_network(certify_analysis(analysis, d.deployed()), net)
    return replace(d, certificate=cert, seconds=time.perf_counter() - start)


def _binding(topology, cands, chosen, complete: bool) -> str:
    """One line: the part no candidate is certified for, and how close the search got."""
    part = next(p for p in PARTS if p not in chosen)
    mine = [c for c in cands if c.part == part]
    uppers = [c.upper for c in mine if c.upper is not None]
    least = min(c.lower for c in mine)
    what = "estimation error (59)" if part == "observer" else "tracking error (61)"
    late = "" if complete else "; the budget ran out before every candidate was bounded: raise design.budget"
    proven = f"the least upper bound proven is {min(uppers):.4g} 1/s, " if uppers else ""
    return (f"{topology.source}: no {part} gain of the search is certified for every admissible order: of the "
            f"{what}, {proven}the least lower bound {least:.4g} 1/s — a shorter schedule.window or longer dwells "
            f"admit fewer signals{late}")


def for_any_order(topology, analysis) -> OrderDesign:
    """``design`` with ``design.for_any_order``: the search, or NotCertifiedError (exit 1) with the binding reason."""
    d = design_for_any_order(topology, analysis)
    if d.certificate is None:
        raise NotCertifiedError(d.reason)
    return d
