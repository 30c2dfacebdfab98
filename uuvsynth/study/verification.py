"""study — closed-loop verification of gains against the thresholds of SPEC B4.

Runs the DESO design and, unless switched off, the comparison law (101) on the double integrator
(49) and/or the 5-DOF vehicle, all in one batched integration, and measures each run: final
tracking, velocity and estimation errors, settling time, peak inputs against the actuator limits,
how often an actuator saturates, and the closest approach.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..graph.topology import Graph, topology_graphs
from ..io.config import Topology
from ..io.modes import Schedule
from ..io.scenario import Thresholds, VerifySettings
from ..lmi.channel import Gains
from ..sim.actuators import Actuators, resolve
from ..sim.models import NOMINAL
from ..sim.simulation import Run, Trajectory, simulate_runs

SETTLING_BAND = 0.1  # m: settling time of e_p is the time after which it stays within this band
FINAL_WINDOW = 2.0  # s: final errors are means over the last 2 s (or the last half of a shorter run)


@dataclass(frozen=True)
class RunMetrics:
    """Measures of one run (SPEC B4).

    Attributes
    ----------
    e_p : float
        ``max_i ‖p_i − p_0 − r_i‖`` averaged over the final window (m; angles in rad).
    e_v : float
        ``max_i ‖v_i − v_0‖`` averaged likewise (m/s, rad/s).
    e_d : float or None
        ``max_i ‖d_i − d̂_i‖`` averaged likewise (DESO runs only).
    settling_time : float or None
        Time after which ``max_i ‖p_i − p_0 − r_i‖ ≤ 0.1`` for good (s); None if it never settles.
    peak_u : float
        ``max_{t,i} ‖u_i‖`` of the commanded input (m/s², rad/s²).
    min_distance : float
        Smallest distance between any two vehicles, leader included (m).
    peak_tau : tuple of 5 float or None
        ``max_{t,i} |τ_k|`` demanded per DOF (N, N, N, N m, N m), nonlinear model only.
    saturation_fraction : float
        Share of the record instants at which some actuator of some vehicle saturates (0 without
        limits).
    """

    e_p: float
    e_v: float
    e_d: float | None
    settling_time: float | None
    peak_u: float
    min_distance: float
    peak_tau: tuple[float, ...] | None = None
    saturation_fraction: float = 0.0


@dataclass(frozen=True)
class ModelResult:
    """DESO and comparison runs of one plant model, with ``baseline_ratio = e_p(101) / e_p(DESO)``."""

    model: str
    deso: RunMetrics
    baseline: RunMetrics | None
    baseline_ratio: float | None


@dataclass(frozen=True)
class Verification:
    """Outcome of ``verify``; owns its exit code (0 passed, 1 a check failed).

    Attributes
    ----------
    passed : bool
    failures : tuple of str
        One human-readable line per failed threshold.
    thresholds : Thresholds
    models : tuple of ModelResult
    evidence : str
        What kind of evidence the runs are (a random-order schedule gives statistical evidence only).
    settings : VerifySettings
        What was run.
    actuators : Actuators
        The actuator numbers the runs were flown with.
    trajectories : tuple of Trajectory
    worst : Verification or None
        ``order: any``: the same runs on the worst signal found (a cyclic schedule), beside this one's
        random admissible signal; both must pass.
    schedule : Schedule or None
        The schedule flown.
    """

    passed: bool
    failures: tuple[str, ...]
    thresholds: Thresholds
    models: tuple[ModelResult, ...]
    evidence: str
    settings: VerifySettings
    actuators: Actuators
    trajectories: tuple[Trajectory, ...]
    worst: Verification | None = None
    schedule: Schedule | None = None

    @property
    def exit_code(self) -> int:
        return 0 if self.passed else 1


def run_metrics(tr: Trajectory) -> RunMetrics:
    """Metrics of SPEC B4 for one run, from its per-sample measures."""
    sr = tr.series
    duration = tr.t[-1]
    final = tr.t >= duration - min(FINAL_WINDOW, duration / 2)
    outside = np.flatnonzero(sr.e_p > SETTLING_BAND)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == sr.e_p.size - 1:
        settling = None
    else:
        settling = float(tr.t[outside[-1] + 1])
    return RunMetrics(
        e_p=float(sr.e_p[final].mean()),
        e_v=float(sr.e_v[final].mean()),
        e_d=float(sr.e_d[final].mean()) if sr.e_d is not None else None,
        settling_time=settling,
        peak_u=float(sr.u_norm.max()),
        min_distance=float(sr.min_distance.min()),
        peak_tau=tuple(float(x) for x in sr.tau.max(axis=0)) if sr.tau is not None else None,
        saturation_fraction=float(sr.saturated.mean()),
    )


def _failures(model: ModelResult, th: Thresholds) -> list[str]:
    out = []
    for key, unit in (("e_p", " m"), ("e_v", " m/s"), ("e_d", "")):
        value = getattr(model.deso, key)
        limit = getattr(th, key)
        if not value <= limit:  # NaN fails too
            out.append(f"{model.model}: DESO {key} = {value:.4g}{unit} exceeds {limit:g}{unit}")
    if model.baseline_ratio is not None and not model.baseline_ratio >= th.baseline_ratio:
        out.append(f"{model.model}: baseline ratio e_p(101)/e_p(DESO) = {model.baseline_ratio:.3g} "
                   f"is below {th.baseline_ratio:g}")
    frac = model.deso.saturation_fraction
    if th.saturation_fraction is not None and not frac <= th.saturation_fraction:
        out.append(f"{model.model}: DESO actuators saturate {100 * frac:.3g} % of the time, "
                   f"above {100 * th.saturation_fraction:g} %")
    return out


def evidence(topology: Topology, settings: VerifySettings) -> str:
    sched = topology.schedule
    if sched is None:
        return "fixed topology"
    if sched.order == "cyclic":
        return "cyclic schedule (the monodromy certificate is exact for it)"
    if sched.order == "any":
        return (f"every admissible order: one random admissible signal (seed {settings.seed}); only the any-order "
                "certificate speaks for all of them")
    return (f"random-order schedule: statistical evidence only, one realisation of the switching "
            f"signal (seed {settings.seed}); try other seeds")


def verify(topology: Topology, gains: Gains, settings: VerifySettings | None = None, *,
           graphs: tuple[Graph, ...] | None = None, record: bool = False,
           progress: Callable[[float], None] | None = None, worst: Schedule | None = None,
           **simulate_options) -> Verification:
    """Simulate the fleet with the given gains and compare the metrics with the thresholds.

    Parameters
    ----------
    topology : Topology
    gains : Gains
        From :func:`uuvsynth.design` (``.synthesis.gains``) or a gains file.
    settings : VerifySettings, optional
        The topology's ``verify:`` section by default.
    graphs : tuple of Graph, optional
        Graph matrices, when the caller has them already.
    record : bool
        Keep whole trajectories (for figures and ``--save``); the metrics never need them.
    progress : callable, optional
        Called with the completed fraction of the simulation.
    worst : Schedule, optional
        ``order: any``: the worst signal found (the any-order certificate's, a cyclic schedule), flown
        too; the verification passes when both do.
    **simulate_options
        Passed to :func:`uuvsynth.sim.simulation.simulate_runs` (``plant``, ``nominal``, ``initial``).

    Raises
    ------
    SimulationError
        A run broke down (exit 4).
    """
    s = settings or topology.verify
    if isinstance(s.uncertainty, tuple):  # a range: this seed's draw
        s = s.realisation(s.seed)
    act = resolve(s.actuators, simulate_options.get("nominal", NOMINAL).params)
    graphs = graphs or topology_graphs(topology)
    trajectories = simulate_runs(topology, graphs, gains, runs_of(s), settings=s, record=record, progress=progress,
                                 actuators=act, **simulate_options)
    v = _judge(topology, s, act, trajectories)
    if worst is None:
        return v
    w = verify(replace(topology, schedule=worst), gains, s, graphs=graphs, record=record, **simulate_options)
    return replace(v, passed=v.passed and w.passed, worst=w,
                   failures=v.failures + tuple(f"worst signal: {f}" for f in w.failures))


def runs_of(s: VerifySettings, seed: int | None = None) -> tuple[Run, ...]:
    models = ("linear", "nonlinear") if s.model == "both" else (s.model,)
    laws = ("deso", "baseline") if s.baseline else ("deso",)
    return tuple(Run(m, law, seed) for m in models for law in laws)


def verify_seeds(topology: Topology, gains: Gains, settings: VerifySettings, seeds, *,
                 graphs: tuple[Graph, ...] | None = None) -> list[Verification]:
    """:func:`verify` of the realisations ``seeds`` of ``settings``, stacked in one propagation.

    Each realisation keeps its own initial state, noise and loss streams (they are per seed, not
    per row), so each verification equals its own :func:`verify`. Not for a random-order schedule
    (its switching signal is drawn from the seed) nor an uncertainty range (a plant per seed).

    Raises
    ------
    SimulationError
        Some realisation broke down (the caller tells which by running them one at a time).
    """
    per_seed = [settings.realisation(seed) for seed in seeds]
    act = resolve(settings.actuators, NOMINAL.params)
    runs = [replace(r, uncertainty=float(ps.uncertainty))
            for ps, seed in zip(per_seed, seeds) for r in runs_of(ps, seed)]
    trajectories = simulate_runs(topology, graphs or topology_graphs(topology), gains, runs, settings=settings,
                                 record=False, actuators=act)
    m = len(runs) // len(seeds)
    return [_judge(topology, s, act, tuple(trajectories[k * m:(k + 1) * m])) for k, s in enumerate(per_seed)]


def _judge(topology: Topology, s: VerifySettings, act: Actuators, trajectories) -> Verification:
    """The verification of one realisation's trajectories against the thresholds."""
    models = ("linear", "nonlinear") if s.model == "both" else (s.model,)
    metrics = {(tr.model, tr.law): run_metrics(tr) for tr in trajectories}
    results = []
    for m in models:
        deso, base = metrics[(m, "deso")], metrics.get((m, "baseline"))
        ratio = None if base is None else (base.e_p / deso.e_p if deso.e_p > 0 else float("inf"))
        results.append(ModelResult(m, deso, base, ratio))
    failures = tuple(f for r in results for f in _failures(r, s.thresholds))
    return Verification(not failures, failures, s.thresholds, tuple(results), evidence(topology, s), s, act,
                        tuple(trajectories), schedule=topology.schedule)
