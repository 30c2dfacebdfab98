"""certificate.network — one hyper-period of the network's event model: the lifted period map and its ρ.

The lifted state is the loop's ``z`` (:class:`~uuvsynth.certificate.network.model.LoopModel`) and the
samples in flight, oldest first; one hyper-period of the event model carried out on its columns by
the one interpreter (:class:`uuvsynth.certificate.events.Interpreter`) is the period map. It is
applied to blocks of vectors: to the identity (ρ by ``eigvals``) for lifted states up to
``DENSE_LIFTED``, to single vectors above it (long delays: many samples in flight), by the one
ARPACK helper (:func:`uuvsynth.certificate.radius.arnoldi_radius`) within a time budget ``BUDGET``.
A hyper-period longer than ``HYPERPERIOD_LIMIT`` steps is refused, naming the rates that would fit.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from math import lcm

import numpy as np

from ...errors import ConfigError
from ...lmi.channel import Gains
from ...lmi.laws import LAWS
from ..events import COMMS, SENSE, SENSING, Events, Interpreter, hyper_period, mode_signal, predicted, sample_period
from ..radius import Method, Radius, arnoldi_radius, dense_radius
from .model import LoopModel, fleet_links

HYPERPERIOD_LIMIT = 200_000  # steps of verify.dt in one hyper-period (200 s at the default dt = 1 ms)
DENSE_LIFTED = 1500  # lifted-state dimension up to which the period map is formed and eigvals used
BUDGET = 20.0  # seconds the matrix-free radius may take before it is "not resolved"
NET_BASIS = 60  # its Krylov basis for k = 1 (the policy's cluster attempt takes 150: radius.CLUSTER_BASIS)
FITTING_RATES = 6  # rates listed when the hyper-period is too long

NICE_RATES = (0.1, 0.2, 0.25, 0.5, 1, 2, 2.5, 4, 5, 8, 10, 12.5, 20, 25, 40, 50, 100, 200, 250, 500, 1000)


@dataclass(frozen=True)
class Window:
    """One hyper-period of the event model from the grid index ``start`` on.

    ``segments``: (grid index, actions there, active mode, steps to the next index).
    ``in_flight``: samples in flight at ``start`` (sensing, comms).
    """

    start: int
    steps: int
    segments: tuple[tuple[int, tuple[str, ...], int, int], ...]
    in_flight: tuple[int, int]
    events: Events


def window_of(topology, sensing, comms, dt: float, period: int, mode: int | None = None) -> Window:
    """The window that starts a whole number of periods in, past every lag (each signal sampled before);
    the schedule's modes, or ``mode`` held throughout (a piece of an ``order: any`` signal)."""
    lags = [round(s.latency / dt) for s in (sensing,) if not s.ideal] + [round(c.delay / dt) for c in (comms,)
                                                                          if not c.ideal]
    start = period * -(-max(lags + [0]) // period)
    end = start + period
    ev = Events.of(sensing, comms, dt, end)
    modes = mode_signal(topology, end, dt, 0) if mode is None else np.full(end, mode)  # cyclic or fixed: no draw
    cuts = set(ev.instants[(ev.instants >= start) & (ev.instants < end)].tolist())
    cuts |= set((np.flatnonzero(np.diff(modes[start:end])) + start + 1).tolist()) | {start}
    cuts = sorted(cuts)
    segments = tuple((k, ev.at(k), int(modes[k]), nxt - k) for k, nxt in zip(cuts, cuts[1:] + [end]))
    flight = []
    for timing in (ev.sensing, ev.comms):
        if timing is None:
            flight.append(0)
            continue
        s = timing.sample
        flight.append(int(np.sum((s < start) & (s + timing.lag >= start))))
    return Window(start, period, segments, (flight[0], flight[1]), ev)


class Columns:
    """The lifted state as blocks of columns — the loop's ``z`` and the samples in flight — the
    :class:`~uuvsynth.certificate.events.Medium` the period map's interpreter acts on."""

    def __init__(self, model: LoopModel, z: np.ndarray, queues: dict, draws=None):
        self.m, self.z, self.queues, self.draws = model, z, queues, draws

    def stacked(self, head: list | None = None) -> np.ndarray:
        """``[z; sensing samples in flight; (head;) comms samples in flight]`` as one array."""
        return np.concatenate([self.z, *self.queues[SENSING], *(head or []), *self.queues[COMMS]])

    def sample(self, signal: str, k: int) -> np.ndarray:
        m = self.m
        if signal == COMMS:
            return self.z[m.packet_rows].copy()
        sample = self.z[m.sample_rows]
        if m.noise_links:  # each link's noise of this sample, after the positions
            draw = next(self.draws) if self.draws is not None else np.zeros((m.noise_links,) + self.z.shape[1:])
            sample = np.concatenate([sample, draw])
        return sample.copy()

    def deliver(self, signal: str, value: np.ndarray, age: float, k: int) -> None:
        m = self.m
        z = self.z.copy()
        if signal == SENSING:
            z[m.held_sensed] = value
        else:
            z[m.held_packets] = value
            if m.extrapolate:  # each packet predicted over its age at delivery
                hp, hv = slice(m.c0, m.c0 + m.mh), slice(m.c0 + m.mh, m.c0 + 2 * m.mh)
                z[hp] = predicted(z[hp], z[hv], age)
        self.z = z

    def hold(self, signal: str, value) -> None:  # a window starts after every lag: no start-up hold
        raise AssertionError("a lifted window has no start-up hold")


class PeriodMap:
    """The lifted transition over one window, applied to blocks of vectors (D, k)."""

    def __init__(self, model: LoopModel, window: Window, dt: float):
        self.m, self.w, self.dt = model, window, dt
        self.ms = model.ms
        self.mc = 2 * model.n if model.comms else 0  # a broadcast in flight: every sender's [q_p; q_v]
        self.size = model.nz + window.in_flight[0] * self.ms + window.in_flight[1] * self.mc
        self.samples = sum(SENSE in actions for _, actions, _, _ in window.segments)  # noise draws per period

    def split(self, Z: np.ndarray) -> dict:
        """The samples in flight of a lifted block ``Z``, per signal, oldest first."""
        m, (fs, fc) = self.m, self.w.in_flight
        cut = m.nz + fs * self.ms
        return {SENSING: deque(np.split(Z[m.nz:cut], fs)) if fs else deque(),
                COMMS: deque(np.split(Z[cut:], fc)) if fc else deque()}

    def walk(self, medium: Columns, observe=None) -> Columns:
        """Carry the window out on ``medium``: each segment's actions, then the flow to the next."""
        interpreter = Interpreter(self.w.events, medium, self.dt, running=True)
        for k, actions, mode, steps in self.w.segments:
            interpreter.act(actions, k)
            if observe is not None:
                observe(medium.z, mode, steps)
            medium.z = self.m.propagate(mode, steps, self.dt, medium.z)
        return medium

    def __call__(self, Z: np.ndarray, noise: np.ndarray | None = None, observe=None) -> np.ndarray:
        """The period map on the columns of Z (D, k).

        ``noise`` (samples · links, k): the noise each sensing sample of the window adds, per link;
        ``observe(z, mode, steps)`` is called with the loop's state at the start of each interval.
        """
        draws = iter(np.split(noise, self.samples)) if noise is not None else None
        return self.walk(Columns(self.m, Z[:self.m.nz], self.split(Z), draws), observe).stacked()


def lifted(topology, graphs, gains: Gains, settings, law: str = "deso", *, noise: bool = False,
           per_link: bool = False, model: LoopModel | None = None) -> PeriodMap:
    """The period map of one law's loop on ``settings``' network over its certified hyper-period.

    Raises
    ------
    ConfigError
        The hyper-period exceeds ``HYPERPERIOD_LIMIT`` steps.
    """
    s = settings
    window = window_of(topology, s.sensing, s.comms, s.dt, certified_period(topology, s))
    model = model or loop_model(graphs, gains, law, s, noise=noise, per_link=per_link)
    return PeriodMap(model, window, s.dt)


def loop_model(graphs, gains: Gains, law: str, s, *, noise: bool = False, per_link: bool = False) -> LoopModel:
    """The loop of ``law`` on the network of the settings ``s``."""
    return LoopModel(tuple(graphs), fleet_links(graphs), gains, LAWS[law], not s.sensing.ideal, not s.comms.ideal,
                     s.comms.extrapolate, noise=noise, per_link=per_link)


def radius_of(op: PeriodMap, budget: float) -> Radius:
    """ρ of a period map: formed up to ``DENSE_LIFTED`` lifted states, else by ARPACK within ``budget`` s."""
    if op.size <= DENSE_LIFTED:
        return Radius(float(dense_radius(op(np.eye(op.size)))), Method.DENSE, op.size)
    return arnoldi_radius(lambda x: op(x[:, None])[:, 0], op.size, basis=NET_BASIS, budget=budget)


def _too_long(topology, settings, parts: dict) -> ConfigError:
    """One line naming the key whose period is too long and the nearest rates that would fit."""
    dt = settings.dt
    rates = {"verify.sensing.rate": settings.sensing.rate, "verify.comms.rate": settings.comms.rate}
    given = [(key, rates[key], p) for key, p in parts.items() if key in rates and rates[key] is not None]
    key, rate, _ = max(given, key=lambda g: HYPERPERIOD_LIMIT + 1 if g[2] is None else g[2])
    others = [p for k, p in parts.items() if k != key and p is not None]
    steps = 1.0 / (rate * dt)
    candidates = {1.0 / (np.floor(steps) * dt), 1.0 / (np.ceil(steps) * dt)} | {
        r for r in NICE_RATES if rate / 2 <= r <= 2 * rate and r * dt <= 1}

    def fits(r: float) -> bool:
        own = sample_period(r, dt, HYPERPERIOD_LIMIT)
        return own is not None and lcm(own, *others) <= HYPERPERIOD_LIMIT

    near = sorted((r for r in candidates if fits(r)), key=lambda r: abs(np.log(r / rate)))[:FITTING_RATES]
    what = "; ".join(f"{k} = {r:g} Hz repeats " + ("not within the limit" if p is None else f"every {p:,} steps")
                     for k, r, p in given)
    return ConfigError(
        f"{topology.source}: {key}: the network's hyper-period (schedule cycle {parts['schedule']:,} steps of "
        f"verify.dt = {dt:g} s; {what}) exceeds the network certificate's limit of {HYPERPERIOD_LIMIT:,} steps; "
        f"rates near {rate:g} Hz that fit: " + ", ".join(f"{r:.10g}" for r in sorted(near)) + " Hz")


def certified_period(topology, settings) -> int:
    """Steps of the hyper-period of ``settings``' network on its grid (``events.hyper_period``).

    Raises
    ------
    ConfigError
        It exceeds ``HYPERPERIOD_LIMIT`` steps: one line naming the key and the rates that would fit.
    """
    s = settings
    period, parts = hyper_period(topology, s.sensing, s.comms, s.dt, HYPERPERIOD_LIMIT)
    if not period:
        raise _too_long(topology, s, parts)
    return period


def law_radius(topology, graphs, gains: Gains, settings, law: str = "deso", *, budget: float = BUDGET,
               model: LoopModel | None = None) -> Radius:
    """ρ of one law's linear closed loop over one hyper-period of ``settings``' network (any, ideal
    included: then it is the schedule's monodromy of the whole loop).

    A random-order schedule has no period: not resolved, and the reason says so.

    Raises
    ------
    ConfigError
        The hyper-period exceeds ``HYPERPERIOD_LIMIT`` steps.
    """
    if topology.schedule is not None and topology.schedule.order == "random":
        return Radius(None, why="a random-order schedule has no period; verify's Monte-Carlo covers it")
    if topology.schedule is not None and topology.schedule.order == "any":
        return Radius(None, why="every admissible order has no period: the network's any-order bounds cover it")
    return radius_of(lifted(topology, graphs, gains, settings, law, model=model), budget)
