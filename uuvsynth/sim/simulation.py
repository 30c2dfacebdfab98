"""sim — closed-loop simulation of a fleet: a short composition of named pieces.

A simulation stacks its runs (plant model × law × realisation) in one :class:`ClosedLoop`
(:func:`stack_runs`), realises the scenario's inputs — disturbance, mode signal, initial states,
plants and network (:func:`realise`) — and lays out the event grid (:class:`EventGrid`). The
stepper (:class:`Stepper`) crosses each interval between events and lands exactly on the next one
— RK4, or exact propagation of the linear rows (too stiff for RK4 at ``dt``, an impaired network,
a large fleet; RK4 for a step where an input limit binds) — while the guards (:class:`Guards`)
stop a run that breaks down and the recorder (:class:`Recorder`) takes the measures at each
record instant; the walker (:class:`Walker`) crosses each span between two updates of the
segment, in one batch of arrays on the linear exact path. A breakdown under RK4 is confirmed at a
step ``CONFIRM_FACTOR`` times smaller before it is reported as the plant's. Within a segment the
active mode, the step terms of the disturbance and the held network inputs are those of its first
instant, so nothing is smeared across RK4 stages.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..certificate.events import Events, grid_steps, mode_signal
from ..errors import ConfigError, IntegrationError, SimulationError
from ..graph.spectra import largest_eigenvalue
from ..graph.topology import Graph
from ..io.config import Topology
from ..io.resources import check_simulation
from ..io.scenario import VerifySettings
from ..io.yamlio import N_DOF
from ..lmi.channel import Gains
from ..lmi.laws import coefficients
from .actuators import Actuators, resolve
from .closedloop import ClosedLoop, Run, Segment
from .grid import EventGrid
from .impairments import Network
from .inputs import Disturbance, InitialState, disturbance_for, paper_disturbance
from .integrate import ROW_STEP_BUDGET, ExactLinear, StepPlan, choose, fastest_rate, splits
from .leader import Leader
from .models import NOMINAL, Plant
from .records import Integration, Recorder, Series, Trajectory
from .segments import Walker
from .stepper import Guards, Stepper

CONFIRM_FACTOR = 4  # a breakdown is re-run at a step this many times smaller before it is blamed on the plant

__all__ = ["Disturbance", "InitialState", "Run", "Series", "Trajectory", "disturbance_for", "mode_signal",
           "paper_disturbance", "simulate", "simulate_runs"]


def simulate(topology: Topology, graphs: tuple[Graph, ...], gains: Gains, *, model: str = "linear",
             law: str = "deso", **kwargs) -> Trajectory:
    """Run one closed loop (see :func:`simulate_runs` for the parameters)."""
    return simulate_runs(topology, graphs, gains, (Run(model, law),), **kwargs)[0]


def _finer(steps: StepPlan, failure: SimulationError, n_steps: int, rows: int) -> StepPlan:
    """The plan that confirms ``failure`` at a smaller step, or an IntegrationError if it does not fit."""
    finer = steps.finer(CONFIRM_FACTOR)
    if float(n_steps) * finer.divisions * rows > ROW_STEP_BUDGET:
        raise IntegrationError(f"{failure}, at a step of {steps.h:.2g} s; confirming it at {finer.h:.2g} s needs "
                               f"{n_steps * finer.divisions:,} steps of {rows:,} rows, beyond the budget of "
                               f"{ROW_STEP_BUDGET:.0e} row-steps: shorten the run to tell the plant from the step")
    return finer


def stack_runs(runs, s: VerifySettings, topology: Topology) -> tuple[list[Run], list[int], list[int]]:
    """The runs with their defaults filled in, stacked linear first (stably): ``(stacked, order, seeds)``.

    ``order[r]`` is the given position of stacked run r; ``seeds`` are the distinct realisations.

    Raises
    ------
    ConfigError
        Several seeds under a random-order schedule, whose switching signal is drawn from the seed.
    """
    runs = [replace(r, seed=s.seed if r.seed is None else r.seed,
                    uncertainty=s.uncertainty if r.uncertainty is None else r.uncertainty) for r in runs]
    order = sorted(range(len(runs)), key=lambda r: runs[r].model != "linear")
    stacked = [runs[r] for r in order]
    seeds = list(dict.fromkeys(r.seed for r in stacked))
    if topology.schedule is not None and topology.schedule.drawn and len(seeds) > 1:
        raise ConfigError("a random-order schedule draws its switching signal from the seed: "
                          "simulate one seed at a time")
    return stacked, order, seeds


@dataclass(frozen=True)
class Scenario:
    """One realisation of the scenario for stacked runs: everything the integration reads.

    Attributes
    ----------
    topology, graphs, gains, settings
        What was asked.
    stacked : tuple of Run
        Linear runs first.
    seeds : tuple of int
        Distinct realisations; ``realisation[r]`` indexes the one of stacked run r.
    loop : ClosedLoop
    disturbance : Disturbance
    grid : EventGrid
    starts : dict of int to ndarray (N, 5)
        Initial outputs of each realisation.
    """

    topology: Topology
    graphs: tuple[Graph, ...]
    gains: Gains
    settings: VerifySettings
    stacked: tuple[Run, ...]
    seeds: tuple[int, ...]
    realisation: np.ndarray
    loop: ClosedLoop
    disturbance: Disturbance
    grid: EventGrid
    starts: dict

    @property
    def networked(self) -> bool:
        return not self.settings.ideal_network

    def network(self) -> Network | None:
        """A fresh network (its streams seeded anew: every attempt sees the same realisation)."""
        s, g = self.settings, self.grid
        return Network(s.sensing, s.comms, self.graphs, self.loop, self.realisation, self.seeds, g.dt, g.n_steps) \
            if self.networked else None

    def initial_state(self) -> np.ndarray:
        """The stacked state at t = 0: ``p̂ = p`` at the seeded start, everything else zero."""
        X = np.zeros((self.loop.rows, N_DOF, self.loop.components))
        X[:, :, 0] = X[:, :, 2] = np.concatenate([self.starts[r.seed] for r in self.stacked])
        return X

    def segment(self, k: int, mode: int, net: Network | None, previous: Segment | None = None) -> Segment:
        """What the right-hand side holds from grid index ``k`` until the next event (the constant and
        step terms of ``previous`` unless a step is due at ``k``)."""
        if previous is not None and not self.grid.is_step[k]:
            d_base = previous.d_base
        else:  # step terms on grid index k are on from k: half a step of slack absorbs rounding of k·dt
            d_base = np.tile(self.disturbance.base((k + 0.5) * self.grid.dt), (self.loop.R, 1))
        return Segment(mode, d_base, net.held(mode) if net is not None else None)

    def where(self, i: int) -> str:
        """Run and follower of stacked row ``i``."""
        n = self.topology.n_followers
        return f"{self.stacked[i // n].label}, follower {self.topology.followers[i % n]}"


def event_grid(topology: Topology, s: VerifySettings, disturbance: Disturbance, seed: int, every: int) -> EventGrid:
    """The events of a run on verify's grid — mode switches, disturbance steps, the network's sampling
    and delivery instants, records every ``every`` steps — worked out here once, for the simulation
    and for whatever asks where a run's right-hand side may change."""
    dt = s.dt
    n_steps = grid_steps(s.duration, dt, "verify.duration")
    step_at = {grid_steps(t_s, dt, "a disturbance step time") for t_s in disturbance.step_times if 0 < t_s < s.duration}
    network = Events.of(s.sensing, s.comms, dt, n_steps)
    return EventGrid.of(n_steps, dt, every, mode_signal(topology, n_steps, dt, seed), step_at,
                        network.instants if network.active else None)


def realise(topology: Topology, graphs: tuple[Graph, ...], gains: Gains, stacked: list[Run], seeds: list[int],
            s: VerifySettings, act: Actuators, plant: Plant | None, nominal: Plant, initial: InitialState | None,
            record: bool) -> Scenario:
    """The scenario's inputs for stacked runs: disturbance, modes, plants, closed loop, starts, grid."""
    n, dt = topology.n_followers, s.dt
    n_steps = grid_steps(s.duration, dt, "verify.duration")
    every = max(1, int(round(s.record_dt / dt)))
    check_simulation(f"{topology.source}: verify", len(stacked) * n, n_steps // every + 2, record)
    disturbance = disturbance_for(s, n)
    grid = event_grid(topology, s, disturbance, seeds[0], every)
    offsets = np.array(topology.formation, dtype=float)
    plants = [plant or Plant.uncertain(r.uncertainty, nominal.params) for r in stacked]
    loop = ClosedLoop(graphs, gains, stacked, plants, nominal, offsets, disturbance.sines, act, Leader.of(s.leader))
    starts = {seed: (initial or InitialState.default(n, seed, s.start, s.leader, offsets)).p for seed in seeds}
    return Scenario(topology, graphs, gains, s, tuple(stacked), tuple(seeds),
                    np.array([seeds.index(r.seed) for r in stacked]), loop, disturbance, grid, starts)


def _step_plans(sc: Scenario, every: int) -> tuple[StepPlan, StepPlan | None]:
    """The integration plan, and with exact propagation the RK4 plan of steps where a limit binds."""
    loop, gains, act = sc.loop, sc.gains, sc.loop.act
    lam_max = [largest_eigenvalue(g) for g in sc.graphs]
    mu = fastest_rate(gains.L_s, gains.K_s, gains.baseline_K_s, lam_max, act.time_constant if loop.lag else None)
    return choose(sc.settings, loop.n, linear_only=not loop.n_non, accel_limited=act.accel_limit is not None, mu=mu,
                  every=every, n_steps=sc.grid.n_steps, rows=loop.rows, where=sc.topology.source)


def _progress(progress: Callable[[float], None] | None, n_steps: int) -> Callable[[int], None]:
    """Tell ``progress`` the completed fraction about a hundred times, as grid index k advances."""
    every = max(1, n_steps // 100)
    due = [every]

    def tell(k: int) -> None:
        if progress is not None and k >= due[0]:
            progress(k / n_steps)
            due[0] = (k // every + 1) * every  # a batch may cross several due points at once
    return tell


def _integrate(sc: Scenario, steps: StepPlan, fallback: StepPlan | None, record: bool,
               progress: Callable[[float], None] | None) -> tuple[Recorder, float, int]:
    """Integrate the whole run with ``steps``: the recorder, the error estimate and the steps taken."""
    loop, grid, dt = sc.loop, sc.grid, sc.grid.dt
    net = sc.network()
    propagator = ExactLinear(loop, sc.graphs, [coefficients(law, sc.gains) for law in loop.laws]) \
        if steps.method == "exact" else None
    stepper = Stepper(loop, steps, fallback, propagator, sc.initial_state())
    guards, recorder = Guards(loop, dt, sc.where), Recorder(loop, sc.stacked, grid.samples.size, record, loop.act)
    walker = Walker(loop, grid, stepper, guards, recorder, _progress(progress, grid.n_steps))
    seg: Segment | None = None
    # A diverging run overflows; that is detected and reported, so NumPy need not warn about it.
    with np.errstate(over="ignore", invalid="ignore"):
        for stops, last in grid.spans():
            e = int(stops[0])
            mode = int(grid.modes[e])
            changed = net.update(e, stepper.X, loop.leader.p(e * dt)) if grid.is_network[e] else False
            if seg is None or changed or mode != seg.mode or grid.is_step[e]:
                seg = sc.segment(e, mode, net, seg)
                stepper.restart()
            walker.span(stops, seg, last)
        recorder.flush()  # the last records' right-hand side, under the same error state
    return recorder, stepper.error, stepper.taken


def _confirmed(sc: Scenario, steps: StepPlan, fallback: StepPlan | None, record: bool, progress):
    """:func:`_integrate`, a breakdown under RK4 confirmed at a finer step: ``(recorder, error, taken, steps)``."""
    try:
        return (*_integrate(sc, steps, fallback, record, progress), steps)
    except SimulationError as failure:
        if steps.method == "exact":  # no step error to blame: the plant itself broke down
            raise
        steps = _finer(steps, failure, sc.grid.n_steps, sc.loop.rows)
        try:
            return (*_integrate(sc, steps, fallback, record, progress), steps)
        except SimulationError as confirmed:
            raise SimulationError(f"{confirmed} (confirmed at a step of {steps.h:.2g} s)") from None


def simulate_runs(topology: Topology, graphs: tuple[Graph, ...], gains: Gains, runs, *,
                  settings: VerifySettings | None = None, plant: Plant | None = None, nominal: Plant = NOMINAL,
                  initial: InitialState | None = None, record: bool = True, actuators: Actuators | None = None,
                  progress: Callable[[float], None] | None = None) -> list[Trajectory]:
    """Run closed loops together on one time grid and record them.

    Parameters
    ----------
    topology : Topology
        Followers, schedule and formation offsets.
    graphs : tuple of Graph
        Graph matrices of the topology's modes (:func:`uuvsynth.graph.topology.topology_graphs`).
    gains : Gains
    runs : sequence of Run
        Plant model, law and realisation of each run; all share the schedule and the disturbance.
    settings : VerifySettings, optional
        Duration, dt, integrator, record interval, seed, disturbance, leader, start, impairments;
        the topology's ``verify:`` section by default.
    plant : Plant, optional
        True vehicle of every nonlinear run; by default the nominal one with C, D, g scaled by
        the run's uncertainty (``settings.uncertainty`` unless the run gives one).
    nominal : Plant
        Model used by the feedback linearisation.
    initial : InitialState, optional
        Initial outputs of every run; by default the seeded scenario of ``settings.start``.
    record : bool
        Store whole trajectories (``p``, ``v``, ``d``, ``u``, ``x_hat``, …), not only the measures
        (taken every ``settings.record_dt``, rounded to a whole number of steps).
    actuators : Actuators, optional
        Overrides the resolution of ``settings.actuators``.
    progress : callable, optional
        Called with the completed fraction, about a hundred times.

    Returns
    -------
    list of Trajectory
        One per run, in the order given.

    Raises
    ------
    SimulationError
        Pitch near ±90° (|cos θ| < COS_THETA_MIN) or a non-finite state, the plant's own: exact
        propagation, or RK4 confirmed at a step ``CONFIRM_FACTOR`` times smaller.
    IntegrationError
        The step the loop needs (or the confirmation) is beyond the budget, or ``rk4`` at an
        unstable ``dt`` (exit 2).
    ConfigError
        Dwell times or disturbance steps not on the time grid, or several seeds under a random-order
        schedule.
    """
    s = settings or topology.verify
    options = {"settings": s, "plant": plant, "nominal": nominal, "initial": initial, "record": record,
               "actuators": actuators}
    if splits(s, topology.n_followers, [r.model for r in runs]):
        linear = [k for k, r in enumerate(runs) if r.model == "linear"]
        out = [None] * len(runs)
        other = [k for k in range(len(runs)) if k not in linear]
        for part, share in ((linear, (0.0, 0.5)), (other, (0.5, 0.5))):
            tell = None if progress is None else (lambda f, a=share: progress(a[0] + a[1] * f))
            for k, tr in zip(part, simulate_runs(topology, graphs, gains, [runs[k] for k in part], progress=tell,
                                                 **options)):
                out[k] = tr
        return out
    stacked, order, seeds = stack_runs(runs, s, topology)
    act = actuators if actuators is not None else resolve(s.actuators, nominal.params)
    sc = realise(topology, graphs, gains, stacked, seeds, s, act, plant, nominal, initial, record)
    steps, fallback = _step_plans(sc, max(1, int(round(s.record_dt / s.dt))))
    recorder, error, taken, steps = _confirmed(sc, steps, fallback, record, progress)
    integration = Integration(steps, error if np.isfinite(error) else float("inf"), taken)
    offsets = np.array(topology.formation, dtype=float)
    out: list[Trajectory | None] = [None] * len(runs)
    for r, original in enumerate(order):
        out[original] = recorder.trajectory(r, stacked[r], stacked[r].seed, sc.grid.record_times,
                                            sc.grid.record_modes, offsets, integration)
    return out
