"""report — the gains file (SPEC B4): what ``design`` (with ``for_network``,
``for_any_order``) and ``tune`` write.

Every gains file has one head (schema, topology, λ0, modes), the gains with the design settings,
and the certificate; the network-aware search adds its candidates. Reading a gains file back is
:mod:`uuvsynth.study.gains`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..io.output import plain, versions
from ..lmi.channel import lift
from ..study.gains import GAINS_SCHEMA
from .analysis import analysis_document
from .certification import certificate_document

if TYPE_CHECKING:
    from ..graph.spectra import Analysis
    from ..lmi.synthesis import LmiResult
    from ..study.design import Design
    from ..study.netdesign import Candidate, NetworkDesign
    from ..study.orderdesign import OrderDesign


def _lmi_document(r: LmiResult) -> dict:
    return {"status": r.status, "iterations": r.iterations, "solve_time_s": r.solve_time_s}


def _gains_head(a: Analysis) -> dict:
    """What every gains file begins with: the schema, the topology and its spectra (SPEC B4)."""
    analysis = analysis_document(a)
    return {"schema": GAINS_SCHEMA, "topology": analysis["topology"], "lambda0": a.lambda0,
            "lambda0_mode": a.lambda0_mode, "modes": analysis["modes"]}


def gains_document(d: Design) -> dict:
    """The gains file of SPEC B4 (``design -o``; ``design --json`` prints the same)."""
    syn, s = d.synthesis, d.synthesis.settings
    obs, ctl = syn.observer, syn.controller
    status = "optimal" if obs.status == ctl.status == "optimal" else f"observer {obs.status}, controller {ctl.status}"
    return plain({
        **_gains_head(d.analysis),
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


def order_candidate_document(c) -> dict:
    """One gain of the any-order search, as the gains file records it."""
    return {"part": c.part, "family": c.family, **c.params, "gain": c.gain, "lower": c.lower, "upper": c.upper,
            "status": c.status}


def order_gains_document(d: OrderDesign) -> dict:
    """The gains file of ``design.for_any_order`` (same schema as ``design``'s): the chosen gains with the
    decay rates they achieve at every eigenvalue, the certificate and the search."""
    dep, s = d.deployed(), d.analysis.topology.design
    G = dep.gains
    return plain({
        **_gains_head(d.analysis),
        "design": {"for_any_order": True, "observer_family": d.observer.family, "controller_family":
                   d.controller.family, "alpha_o": dep.alpha_o, "alpha_c": dep.alpha_c,
                   "objective": "least proven worst-case growth rate over every admissible signal",
                   "solver": s.solver, "tolerance": s.tolerance},
        "observer": {"L_s": G.L_s, "L": lift(G.L_s[:, None])},
        "controller": {"K_s": G.K_s, "K": lift(G.K_s[None, :])},
        "baseline": {"equation": "(101)/(102)", "K_s": G.baseline_K_s, "K": lift(G.baseline_K_s[None, :])},
        "certificate": certificate_document(d.certificate),
        "search": {"budget_s": d.budget, "seconds": d.seconds, "complete": d.complete,
                   "candidates": [order_candidate_document(c) for c in d.candidates]},
        "versions": versions(),
    })


def network_candidate_document(c: Candidate) -> dict:
    """One candidate of the network-aware search, as the gains file records it."""
    peak = c.peak
    return {"family": c.family, **c.params, "status": c.status, "alpha_o": c.alpha_o, "alpha_c": c.alpha_c,
            "rho_net": c.rho, "noise_e_p": c.noise, "run_e_p": c.e_p,
            "predicted_e_p": None if c.e_p is None else c.objective,
            "peak_input": None if peak is None else [float(x) for x in peak]}


def network_search_document(d: NetworkDesign) -> dict:
    """The search of the network-aware design: objective, constraints, budget, every candidate."""
    from ..study.netdesign import EXCEED

    reused = {"reused": True} if d.reused else {}  # the earlier search of the same file (io.cache)
    return {
        "objective": "predicted e_p = noise RMS (periodic Lyapunov) + the worst e_p of the noise-free linear "
                     "run's second half", **reused,
        "constraints": {"rho_net_max": d.rho_max, "peak_input_limit": None if d.limit is None else list(d.limit),
                        "sigmas": None if d.chosen is None else d.chosen.sigmas, "exceed_per_run": EXCEED},
        "budget_s": d.budget, "seconds": d.seconds, "complete": d.complete,
        "chosen": None if d.chosen is None else network_candidate_document(d.chosen),
        "frontier": [network_candidate_document(c) for c in d.frontier],
        "candidates": [network_candidate_document(c) for c in d.candidates],
    }


def network_gains_document(d: NetworkDesign) -> dict:
    """The gains file (same schema as ``design``'s, readable by ``certify --gains`` and ``verify -g``)."""
    c, s = d.chosen, d.analysis.topology.design
    return plain({
        **_gains_head(d.analysis),
        "design": {"for_network": True, "family": c.family, **c.params, "alpha_o": c.alpha_o, "alpha_c": c.alpha_c,
                   "objective": "predicted e_p", "solver": s.solver, "tolerance": s.tolerance},
        "observer": {"L_s": c.gains.L_s, "L": lift(c.gains.L_s[:, None])},
        "controller": {"K_s": c.gains.K_s, "K": lift(c.gains.K_s[None, :])},
        "baseline": {"equation": "(101)/(102)", "K_s": c.gains.baseline_K_s, "K": lift(c.gains.baseline_K_s[None, :])},
        "certificate": certificate_document(d.certificate),
        "search": network_search_document(d),
        "versions": versions(),
    })
