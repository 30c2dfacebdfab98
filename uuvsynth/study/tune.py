"""study — tune: the certified design with the smallest 95th-percentile e_p under the file's scenario.

Search (each candidate is a sweep point, :func:`uuvsynth.study.sweep.evaluate`: design + certificate +
Monte-Carlo verify with the same seeds, impairments included):

0. with ``for_network`` (the file's ``design.for_network``), the network search's gains
   (:mod:`uuvsynth.study.netdesign`); with ``for_any_order`` (``design.for_any_order``), the gains of
   the search for every admissible order (:mod:`uuvsynth.study.orderdesign`); the refinement below
   stays in the LMI family (an ``order: any`` file's LMI candidates are certified only with the
   any-order certificate);
1. the file's own design, then a coarse log-grid of the decay rates, ``observer_decay × controller_decay`` over
   ``COARSE_OBSERVER × COARSE_CONTROLLER`` at the file's γ, with ``paper_strict`` off (the decay
   rates are what is searched);
2. refinement around the best certified point so far: each decay rate × 2^{±1/2} and γ × 10^{±1},
   one neighbour at a time, best first, until the budget of candidates is spent or no neighbour
   improves; the step halves (in the exponent) when a round finds nothing better.

The score is the 95th percentile of e_p over the runs; a candidate that is not certified, or whose
runs break down, does not compete; on a file that declares a network, certified includes the
network certificate (ρ_net < 1 on the network flown), as ``design`` certifies. Ties go to the lower
peak force. The frontier — every candidate not beaten on both e_p (p95) and peak force — is what
accuracy costs in thrust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from ..io.config import Topology, parse_topology
from .sweep import Executor, apply

if TYPE_CHECKING:
    from .design import Design

COARSE_OBSERVER = (0.25, 0.5, 1.0, 2.0, 4.0)  # 1/s
COARSE_CONTROLLER = (0.1, 0.25, 0.5)  # 1/s
DEFAULT_BUDGET = 24
MIN_RUNS = 8  # realisations per candidate unless asked (or verify.runs is more): a p95 of fewer is noise


@dataclass(frozen=True)
class Candidate:
    """One design tried, with its Monte-Carlo result (a sweep row)."""

    observer_decay: float
    controller_decay: float
    gamma: float
    row: dict
    for_network: bool = False  # the design.for_network search's gains (the decay rates are not used)
    for_any_order: bool = False  # the design.for_any_order search's gains (likewise)

    @property
    def point(self) -> dict:
        if self.for_network:
            return {"design.for_network": True}
        if self.for_any_order:
            return {"design.for_any_order": True}
        return {"design.for_network": False, "design.paper_strict": False, "design.observer_decay": self.observer_decay,
                "design.controller_decay": self.controller_decay, "design.gamma": self.gamma}

    @property
    def score(self) -> float:
        """p95 of e_p (m); inf when not certified or a run broke down."""
        p95 = self.row.get("e_p_p95")
        return float(p95) if self.row.get("certified") and p95 is not None and math.isfinite(p95) else math.inf

    @property
    def force(self) -> float:
        f = self.row.get("peak_force")
        return math.inf if f is None else float(f)


@dataclass(frozen=True)
class Tuning:
    """Every candidate in the order tried, the best one, and the e_p / peak-force frontier."""

    candidates: tuple[Candidate, ...]
    best: Candidate | None
    runs: int
    budget: int

    @property
    def frontier(self) -> tuple[Candidate, ...]:
        ok = sorted((c for c in self.candidates if math.isfinite(c.score)), key=lambda c: (c.score, c.force))
        out: list[Candidate] = []
        for c in ok:  # by rising e_p: keep each that needs less force than every better one
            if not out or c.force < out[-1].force:
                out.append(c)
        return tuple(out)


def _key(od: float, oc: float, g: float) -> tuple[float, float, float]:
    return (round(od, 12), round(oc, 12), round(g, 12))


def tune(document: dict, source: str, runs: int, budget: int = DEFAULT_BUDGET, *,
         start: tuple[float, float, float] = (2.0, 0.5, 1.0), for_network: bool = False,
         for_any_order: bool = False, executor: Executor | None = None,
         progress: Callable[[float], None] | None = None) -> Tuning:
    """Search decay rates and γ for the best certified design (see the module docstring).

    Parameters
    ----------
    document : dict
        The topology document (its ``verify:`` section is the scenario).
    source : str
        The topology file (for messages).
    runs : int
        Monte-Carlo realisations per candidate (seeds ``verify.seed`` onwards, the same for all).
    budget : int
        Candidates to evaluate at most (the coarse grid is cut to it).
    start : (observer_decay, controller_decay, gamma)
        The file's own design (its α_o, α_c, γ): the first candidate, so the result is never worse
        than what the user has; its γ is the coarse grid's.
    for_network : bool
        Start from the ``design.for_network`` gains (the file's own when it sets it): the first
        candidate; the LMI grid and its refinement follow.
    for_any_order : bool
        Likewise, from the ``design.for_any_order`` gains.
    executor : Executor, optional
        An entered :class:`uuvsynth.study.sweep.Executor`; by default this process.
    """
    ex = executor or Executor(workers=1)
    if for_any_order:  # the grid is of LMI designs: the file's own search is the first candidate alone
        document = apply(document, {"design.for_any_order": False})
    tried: dict[tuple, Candidate] = {}

    def evaluate(points: list[tuple]) -> None:
        points = [p for p in dict.fromkeys(_key(*p[:3]) + p[3:] for p in points) if p not in tried]
        points = points[:budget - len(tried)]
        if not points:
            return
        rows: dict[int, dict] = {}
        ex.run([(document, source, Candidate(*p[:3], {}, *p[3:]).point, runs) for p in points], rows.__setitem__)
        for k, p in enumerate(points):
            tried[p] = Candidate(*p[:3], rows[k], *p[3:])
        if progress is not None:
            progress(len(tried) / budget)

    def best(lmi: bool = False) -> Candidate | None:
        ok = [c for c in tried.values()
              if math.isfinite(c.score) and not (lmi and (c.for_network or c.for_any_order))]
        return min(ok, key=lambda c: (c.score, c.force)) if ok else None

    first = [(*start, True)] if for_network else [(*start, False, True)] if for_any_order else []
    evaluate(first + [start] + [(od, oc, start[2]) for od in COARSE_OBSERVER for oc in COARSE_CONTROLLER])
    step = 0.5  # in log2 of the decay rates
    while len(tried) < budget and (b := best(lmi=True)) is not None and step >= 0.125:
        before = len(tried)
        around = [(b.observer_decay * 2 ** s, b.controller_decay, b.gamma) for s in (-step, step)]
        around += [(b.observer_decay, b.controller_decay * 2 ** s, b.gamma) for s in (-step, step)]
        around += [(b.observer_decay, b.controller_decay, b.gamma * 10 ** (2 * s)) for s in (-step, step)]
        evaluate(around)
        if best(lmi=True) is b:
            step /= 2
        if len(tried) == before and best(lmi=True) is b:
            break
    return Tuning(tuple(tried.values()), best(), runs, budget)


def tune_plan(topology: Topology, runs: int | None = None, budget: int | None = None) -> tuple[int, int]:
    """Runs per candidate and the budget of candidates: those asked, else ``max(MIN_RUNS, verify.runs)``
    and ``DEFAULT_BUDGET``."""
    return runs or max(MIN_RUNS, topology.verify.runs), budget or DEFAULT_BUDGET


def tune_topology(topology: Topology, document: dict, runs: int, budget: int, *, executor: Executor | None = None,
                  progress: Callable[[float], None] | None = None) -> Tuning:
    """:func:`tune`, started from the topology file's own design (its α_o, α_c, γ, ``for_network`` and
    ``for_any_order``).

    ``document`` is the file's document (:func:`uuvsynth.io.yamlio.read_yaml`) that ``topology`` was parsed from.
    """
    d = topology.design
    return tune(document, topology.source, runs, budget, start=(d.alpha_o, d.alpha_c, d.gamma),
                for_network=d.for_network, for_any_order=d.for_any_order, executor=executor, progress=progress)


def tuned_design(t: Tuning, document: dict, topology: Topology) -> Design:
    """The design of the best candidate ``t.best`` (not None), for the gains file: the file's document
    with the candidate's point applied, under the file's hash (the gains stay the file's)."""
    from .design import design  # cvxpy only when designing

    return design(parse_topology(apply(document, t.best.point), topology.source, sha256=topology.sha256))
