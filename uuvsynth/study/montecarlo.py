"""study — Monte-Carlo verify: N seeded realisations of the closed loop and their statistics.

Realisations of the linear model are stacked in batches of up to ``BATCH_ROWS`` rows and
propagated together (:func:`uuvsynth.study.verification.verify_seeds`), each equal to its own run.

Realisation ``k`` of a run with ``verify.seed = S`` is seed ``S + k``: its initial positions, its
noise and packet-loss streams, the order of a random-order schedule and, when ``verify.uncertainty``
is a range ``[low, high]``, the plant's factor drawn uniformly on its own stream
(:meth:`uuvsynth.io.scenario.VerifySettings.realisation`). So ``uuvsynth verify --seed S+k`` replays
realisation ``k`` exactly, and the worst seed can be replayed with ``--plots``.

A run passes when every threshold of ``verify`` holds (both models and the baseline ratio, as for
one run); a run that breaks down (divergence, pitch singularity) fails. The pass rate comes with its
Wilson score interval (95 %), which stays inside [0, 1] and is honest at 0 and N successes, where
the normal approximation claims certainty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..errors import SimulationError
from ..graph.topology import Graph, topology_graphs
from ..io.config import Topology
from ..io.modes import Schedule
from ..io.scenario import VerifySettings
from ..lmi.channel import Gains
from .verification import Verification, evidence, runs_of, verify, verify_seeds

Z95 = 1.959963984540054  # standard normal quantile of 0.975
METRICS = ("e_p", "e_v", "e_d")


def wilson(passed: int, runs: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    passed, runs : int
        Successes and trials (``runs ≥ 1``).
    z : float
        Normal quantile (1.96 for 95 %).

    Returns
    -------
    low, high : float
        ``(p̂ + z²/2n ∓ z √(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)``.
    """
    n = float(runs)
    p = passed / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    scale = 1 + z * z / n
    return max(0.0, (centre - half) / scale), min(1.0, (centre + half) / scale)


@dataclass(frozen=True)
class RunOutcome:
    """One realisation, as plain numbers (what a worker returns).

    ``e_p``, ``e_v``, ``e_d`` are the worst over the models of the DESO runs (m, m/s, m/s²), ``inf``
    for a run that broke down; ``peak_force`` is the largest |X|, |Y|, |Z| the nonlinear model
    demanded (N), or None without it; ``uncertainty`` the plant factor of this realisation.
    """

    seed: int
    passed: bool
    e_p: float
    e_v: float
    e_d: float
    peak_force: float | None
    uncertainty: float
    failures: tuple[str, ...]


def _quantile(x: np.ndarray, q: float) -> float:
    """Linear-interpolation quantile of sorted ``x`` (NumPy's default) that keeps a broken-down
    run's ``inf``: ``inf`` when it interpolates towards one, never ``inf − inf = nan``."""
    k = (x.size - 1) * q
    lo, g = int(np.floor(k)), k - np.floor(k)
    if g == 0.0:
        return float(x[lo])
    a, b = float(x[lo]), float(x[lo + 1])
    return b if math.isinf(b) else a + g * (b - a)


def _severity(o: RunOutcome) -> tuple:
    """Order of badness: failed before passed, then larger e_p, then the lower seed."""
    return (not o.passed, o.e_p, -o.seed)


@dataclass(frozen=True)
class MonteCarlo:
    """Statistics of N realisations; owns the exit code (0 when the pass rate reaches
    ``min_pass_rate``, else 1).

    Attributes
    ----------
    outcomes : tuple of RunOutcome
        In seed order.
    min_pass_rate : float
    evidence : str
        What the runs are evidence of (a random-order schedule: statistical evidence).
    table : Verification or None
        The whole verification of the worst run that did not break down (its detailed table),
        None when every run broke down.
    worst_signal : MonteCarlo or None
        ``order: any``: the same seeds flown on the worst signal found (``worst_schedule``, a cyclic
        schedule), beside these runs' random admissible signals; both must pass.
    worst_schedule : Schedule or None
    """

    outcomes: tuple[RunOutcome, ...]
    min_pass_rate: float
    evidence: str
    table: Verification | None = None
    worst_signal: MonteCarlo | None = None
    worst_schedule: Schedule | None = None

    @property
    def runs(self) -> int:
        return len(self.outcomes)

    @property
    def passed(self) -> int:
        return sum(o.passed for o in self.outcomes)

    @property
    def pass_rate(self) -> float:
        return self.passed / self.runs

    @property
    def ci95(self) -> tuple[float, float]:
        return wilson(self.passed, self.runs)

    def quantiles(self) -> dict[str, dict[str, float]]:
        """Median, 95th percentile and maximum of each metric over the runs."""
        out = {}
        for key in METRICS:
            x = np.sort([getattr(o, key) for o in self.outcomes])
            out[key] = {"median": _quantile(x, 0.5), "p95": _quantile(x, 0.95), "max": float(x[-1])}
        return out

    @property
    def worst(self) -> RunOutcome:
        """The failed run with the largest e_p, else the run with the largest e_p."""
        return max(self.outcomes, key=_severity)

    @property
    def peak_force(self) -> float | None:
        forces = [o.peak_force for o in self.outcomes if o.peak_force is not None]
        return max(forces) if forces else None

    @property
    def exit_code(self) -> int:
        worst_ok = self.worst_signal is None or self.worst_signal.exit_code == 0
        return 0 if self.pass_rate >= self.min_pass_rate and worst_ok else 1


BATCH_ROWS = 2048  # stacked rows (runs × followers) of one batched propagation of linear realisations


def _outcome(seed: int, s: VerifySettings, v: Verification) -> RunOutcome:
    deso = [m.deso for m in v.models]
    forces = [max(m.peak_tau[:3]) for m in deso if m.peak_tau is not None]
    return RunOutcome(seed, v.passed, max(m.e_p for m in deso), max(m.e_v for m in deso),
                      max((m.e_d for m in deso if m.e_d is not None), default=0.0), max(forces) if forces else None,
                      float(s.uncertainty), v.failures)


def _batch(topology: Topology, gains: Gains, s: VerifySettings, seeds: list[int], graphs):
    """Outcomes and verifications of ``seeds`` in one propagation when the case allows it (the linear
    model, a fixed or cyclic schedule), else — or when one of them breaks down — one at a time."""
    random_order = topology.schedule is not None and topology.schedule.drawn
    if len(seeds) > 1 and s.model == "linear" and not random_order:
        try:
            vs = verify_seeds(topology, gains, s, seeds, graphs=graphs)
            return [(_outcome(seed, s.realisation(seed), v), v) for seed, v in zip(seeds, vs)]
        except SimulationError:
            pass  # which realisation broke down, and its own message: one by one
    return [_realise(topology, gains, s, seed, graphs) for seed in seeds]


def _realise(topology: Topology, gains: Gains, settings: VerifySettings, seed: int,
             graphs: tuple[Graph, ...] | None) -> tuple[RunOutcome, Verification | None]:
    s = settings.realisation(seed)
    try:
        v = verify(topology, gains, s, graphs=graphs)
    except SimulationError as exc:
        inf = float("inf")
        return RunOutcome(seed, False, inf, inf, inf, None, float(s.uncertainty), (str(exc),)), None
    return _outcome(seed, s, v), v


def monte_carlo(topology: Topology, gains: Gains, settings: VerifySettings | None = None, *,
                runs: int | None = None, graphs: tuple[Graph, ...] | None = None,
                progress: Callable[[float], None] | None = None, worst: Schedule | None = None) -> MonteCarlo:
    """Verify ``runs`` seeded realisations (``verify.runs`` by default), seeds ``S, S+1, …``.

    Parameters
    ----------
    topology : Topology
    gains : Gains
    settings : VerifySettings, optional
        The topology's ``verify:`` section by default; its ``seed`` is the first realisation's.
    runs : int, optional
        Overrides ``settings.runs``.
    graphs : tuple of Graph, optional
    progress : callable, optional
        Called with the completed fraction after each run.
    worst : Schedule, optional
        ``order: any``: the worst signal found (a cyclic schedule), flown on the same seeds too.
    """
    s = settings or topology.verify
    n = runs or s.runs
    graphs = graphs or topology_graphs(topology)
    outcomes = []
    table, table_outcome = None, None  # only the worst verification is kept, not N of them
    per_batch = max(1, BATCH_ROWS // (topology.n_followers * len(runs_of(s))))
    for first in range(0, n, per_batch):
        seeds = list(range(s.seed + first, s.seed + min(n, first + per_batch)))
        for outcome, v in _batch(topology, gains, s, seeds, graphs):
            outcomes.append(outcome)
            if v is not None and (table_outcome is None or _severity(outcome) > _severity(table_outcome)):
                table, table_outcome = v, outcome
        if progress is not None:
            progress(len(outcomes) / n)
    label = evidence(topology, s)
    if topology.schedule is not None and topology.schedule.drawn:
        label = (f"{'random-order' if topology.schedule.order == 'random' else 'every-order'} schedule: statistical "
                 f"evidence over {n} realisations of the switching signal (seeds {s.seed}–{s.seed + n - 1})")
    inner = None if worst is None else monte_carlo(replace(topology, schedule=worst), gains, s, runs=n, graphs=graphs)
    return MonteCarlo(tuple(outcomes), s.min_pass_rate, label, table, inner, worst)
