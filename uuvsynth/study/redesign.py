"""study — is the topology N-1 securable if we redesign after a failure? One design per degraded topology.

For every failure the whole design pipeline runs on the degraded topology (analysis, LMIs with the
file's design settings, certificate), one LMI solve per distinct λ₀ — a design depends on the
topology only through λ₀, and the compiled cvxpy problem is re-used across λ₀ (DPP). The other
reading, given gains, is :func:`uuvsynth.study.whatif.what_if`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..certificate.recertify import Deployed, certify_analysis
from ..certificate.verdict import failed
from ..errors import InfeasibleError, SolverError
from ..graph.topology import assumption_message
from ..io.config import DesignSettings, Topology
from .failures import (
    FailureResult,
    FailureVerdict,
    check_size,
    failures_of,
    from_certificate,
    pair_cases,
    ranked,
    without,
)

if TYPE_CHECKING:
    from ..lmi.synthesis import Synthesis

# Degraded topologies whose λ₀ lie within this (relative) of a group's least share one design, posed at
# that least λ₀: the LMI at λ₀ holds at every λ ≥ λ₀ (the −2λS term only helps, S ≽ 0), so nothing is
# lost, and symmetric losses — equal spectra up to rounding — cost one solve.
SAME_LAMBDA0 = 1e-9


@dataclass(frozen=True)
class Redesign(FailureVerdict):
    """Every single failure (and with ``pairs`` every double one), each with gains designed for the
    degraded topology, ranked: ``exit_code`` is 0 when every single failure has a certified design
    (N-1 securable by redesign), else 1.

    Attributes
    ----------
    settings : DesignSettings
        What every design was asked (the topology's ``design:`` section unless overridden).
    designs : int
        LMI syntheses solved: one per distinct λ₀ (``SAME_LAMBDA0``).
    """

    topology: Topology
    settings: DesignSettings
    singles: tuple[FailureResult, ...]
    pairs: tuple[FailureResult, ...] | None
    pairs_total: int
    designs: int
    reading = "redesign"

    @staticmethod
    def verdict(r: FailureResult) -> str:
        """``certified``; ``unreachable`` (Assumption 2/3 fails: no gains can help); ``infeasible``
        (no gains from the LMIs with these settings); ``not certified`` (designed, a check fails)."""
        if r.certified:
            return "certified"
        if r.unreachable:
            return "unreachable"
        return "infeasible" if r.synthesis is None else "not certified"


def _same_lambda0(lam: list[float]) -> list[list[int]]:
    """Indices grouped by λ₀: sorted, a group holds the λ₀ within ``SAME_LAMBDA0`` of its least."""
    groups: list[list[int]] = []
    for k in sorted(range(len(lam)), key=lam.__getitem__):
        if groups and lam[k] <= lam[groups[-1][0]] * (1 + SAME_LAMBDA0):
            groups[-1].append(k)
        else:
            groups.append([k])
    return groups


def _no_design(case, analysis, reason: str) -> FailureResult:
    a = analysis.assumption
    return FailureResult(tuple(case), analysis.lambda0, a.unreachable, False, None, None, None, (reason,), -np.inf)


def _certified(case, analysis, syn: Synthesis, checks) -> FailureResult:
    """The design certificate of ``syn`` on a degraded topology: its LMI checks and the numbers."""
    s = syn.settings
    cert = certify_analysis(analysis, Deployed(syn.gains, s.alpha_o, s.alpha_c, "redesigned"))
    reasons = failed(checks) + cert.reasons
    r = from_certificate(case, cert)
    return replace(r, certified=r.certified and not reasons, reasons=reasons, synthesis=syn)


def _redesigned(topology: Topology, settings: DesignSettings, cases) -> tuple[list[FailureResult], int]:
    """Design and certify every degraded topology, one synthesis per distinct λ₀; and how many there were.

    When a degraded topology's own design fails a check of the numbers (a schedule's monodromy),
    the designs for smaller λ₀ are tried, nearest first: each meets every LMI at this λ₀ too (with
    larger gains), so the answer "no certified design" is given only when none of them certifies.
    """
    from ..certificate.checks import synthesis_checks  # cvxpy only on this path
    from ..graph.spectra import analyze
    from ..lmi.synthesis import synthesize

    analyses = [analyze(replace(without(topology, case), design=settings)) for case in cases]
    out: list[FailureResult | None] = [None] * len(cases)
    reachable = []
    for k, a in enumerate(analyses):
        if a.assumption.holds:
            reachable.append(k)
        else:  # a property of the topology: no gains can help
            out[k] = _no_design(cases[k], a, assumption_message(a.topology, a.assumption.unreachable))
    groups = [[reachable[i] for i in g] for g in _same_lambda0([analyses[k].lambda0 for k in reachable])]
    sound: list[tuple[Synthesis, list]] = []  # designs whose LMI checks pass, by increasing λ₀
    for group in groups:
        first = analyses[group[0]]
        try:
            syn = synthesize(first.lambda0, settings, switching=topology.switching)
        except InfeasibleError as exc:  # with these settings; other settings may still succeed
            for k in group:
                out[k] = _no_design(cases[k], analyses[k], f"{analyses[k].topology.source}: {exc}")
            continue
        except SolverError as exc:  # the tool failed, not the topology: an error that names the case
            raise SolverError(f"{first.topology.source}: {exc}") from None
        checks, _ = synthesis_checks(syn, first.topology.source)
        for k in group:
            r = _certified(cases[k], analyses[k], syn, checks)
            if not r.certified and not failed(checks):
                tried = (_certified(cases[k], analyses[k], *other) for other in reversed(sound))
                r = next((alt for alt in tried if alt.certified), None) or replace(
                    r, reasons=r.reasons + (f"nor do the {len(sound)} designs for smaller λ0 certify it",))
            out[k] = r
        if not failed(checks):
            sound.append((syn, checks))
    return out, len(groups)


def what_if_redesign(topology: Topology, settings: DesignSettings | None = None, pairs: bool = False) -> Redesign:
    """Design new gains for every degraded topology and certify them: is ``topology`` N-1
    securable by redesign?

    For each single failure (and, with ``pairs``, double ones) the degraded topology gets the whole
    design pipeline — analysis, the LMIs at its λ₀, the certificate (LMI residuals and the
    certificate from the numbers) — except that degraded topologies with the same λ₀ share one
    synthesis. A failure has no certified design when the leader no longer reaches every follower
    (no gains can help), when the LMIs are infeasible at its λ₀ with ``settings``, or when the
    designed gains fail a check (a switching schedule's monodromy, say) and so do the designs for
    every smaller λ₀ of the run (which meet its LMIs too, with larger gains).

    Parameters
    ----------
    topology : Topology
        The nominal topology.
    settings : DesignSettings, optional
        Overrides the topology's ``design:`` section, for every design.
    pairs : bool
        Also every pair of single failures, up to ``PAIRS_LIMIT`` (a seeded sample beyond).

    Raises
    ------
    SolverError
        A solver failed on a design (a failure of the tool, never a verdict on the topology).
    """
    check_size(topology)
    settings = settings or topology.design
    singles = failures_of(topology)
    single_results, designs = _redesigned(topology, settings, [(f,) for f in singles])
    pair_results, total = None, 0
    if pairs:
        cases, total = pair_cases(topology, singles)
        results, more = _redesigned(topology, settings, cases)
        pair_results, designs = ranked(results), designs + more
    return Redesign(topology, settings, ranked(single_results), pair_results, total, designs)
