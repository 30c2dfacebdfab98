"""certificate — the network's event model on verify's time grid, and its one interpreter.

What happens at grid index ``k`` (time ``k · dt``) is decided here, once, and carried out here,
once, for every stage that needs it: the simulator (:class:`uuvsynth.sim.impairments.Network`), the
network certificate's lifted period map and its second-moment map under loss
(:mod:`uuvsynth.certificate.network`):

* the active mode of the schedule (:func:`mode_signal`);
* the sampling instants of each held signal, ``round(k / (rate · dt))`` (every step when the rate
  is continuous but a lag is asked), and their delivery a whole number of steps later,
  ``round(lag / dt)`` (:class:`Timing`);
* the order of the actions at one index (:meth:`Events.at`): sensing sample, sensing delivery,
  broadcast, packet delivery — a sample taken and delivered at the same index (no lag) is used at
  once;
* what the actions do (:class:`Interpreter`): a sample goes in flight, first in, first out; its
  delivery is what the receivers hold until the next one; before the first delivery every vehicle
  holds the first sample (the start-up hold); a timestamped packet's position is predicted over its
  age (:func:`predicted`). Each consumer supplies the :class:`Medium` it acts on — arrays of the
  fleet's states, or columns of a lifted matrix — and a new impairment is one edit here;
* which physical links exist and how the active mode combines their samples (:class:`Links`):
  ``y_i = Σ_j a_ij m_ij + b_i m_i0`` with the weights of the mode active when the value is *used*.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property, lru_cache
from math import lcm
from typing import Protocol

import numpy as np

from ..errors import ConfigError
from ..graph.topology import Graph

GRID_TOL = 1e-6  # relative: how close τ/dt must be to an integer for an instant to lie on the grid

# The actions of one grid index, in the order they are taken, and the held signal each acts on.
SENSE, SENSED, SEND, RECEIVED = "sense", "sensed", "send", "received"
ORDER = (SENSE, SENSED, SEND, RECEIVED)
SENSING, COMMS = "sensing", "comms"
SIGNAL = {SENSE: SENSING, SENSED: SENSING, SEND: COMMS, RECEIVED: COMMS}
SAMPLES = (SENSE, SEND)  # the actions that take a sample; the others deliver one


def grid_steps(tau: float, dt: float, what: str) -> int:
    """``tau / dt`` as a whole number of steps, or a ConfigError naming ``what``."""
    k = tau / dt
    if abs(k - round(k)) > GRID_TOL * max(1.0, k) or round(k) < 1:
        raise ConfigError(f"verify.dt: {what} ({tau:g} s) is not a whole number of time steps of {dt:g} s; "
                          "choose a dt that divides it")
    return round(k)


def mode_signal(topology, n_steps: int, dt: float, seed: int) -> np.ndarray:
    """Index of the active mode for each of ``n_steps`` grid steps (SPEC B1 schedule).

    Cyclic schedules repeat the sequence; random ones draw each next entry uniformly (seeded); ``order:
    any`` draws a random admissible signal (seeded).
    """
    sched = topology.schedule
    if sched is None:
        return np.zeros(n_steps, dtype=np.int64)
    if sched.order == "any":
        return _admissible_signal(topology, n_steps, dt, seed)
    lengths = np.array([grid_steps(t, dt, f"dwell of schedule entry {k}") for k, t in enumerate(sched.dwell)])
    seq = np.array(sched.sequence)
    reps = int(np.ceil(n_steps / lengths.min())) + 1  # enough entries in the worst case
    if sched.order == "cyclic":
        entries = np.resize(np.arange(seq.size), reps)
    else:
        entries = np.random.default_rng(seed).integers(seq.size, size=reps)
    return np.repeat(seq[entries], lengths[entries])[:n_steps]


def _admissible_signal(topology, n_steps: int, dt: float, seed: int) -> np.ndarray:
    """A random signal ``order: any`` admits (:func:`uuvsynth.graph.signals.walk`, seeded), on the grid."""
    from ..graph.signals import admissible, walk
    from ..graph.topology import topology_graphs

    out, k = np.empty(n_steps, dtype=np.int64), 0
    for mode, dwell in walk(admissible(topology_graphs(topology), topology.schedule), np.random.default_rng(seed)):
        steps = grid_steps(dwell, dt, f"dwell {dwell:g} s of schedule.dwell")
        out[k:k + steps] = mode
        k += steps
        if k >= n_steps:
            return out


def schedule_steps(topology, dt: float) -> int:
    """Steps of one cycle of a cyclic schedule (1 for a fixed topology, and for ``order: any``: no cycle,
    its pieces are the network certificate's, :mod:`uuvsynth.certificate.network.orders`)."""
    sched = topology.schedule
    if sched is None or sched.order == "any":
        return 1
    return sum(grid_steps(t, dt, f"dwell of schedule entry {k}") for k, t in enumerate(sched.dwell))


@dataclass(frozen=True)
class Timing:
    """Grid indices at which a held signal is sampled and delivered.

    Attributes
    ----------
    sample : ndarray of int
        Sampling instants ``round(k / (rate · dt))`` (every step when continuous).
    lag : int
        Steps from a sample to its delivery.
    """

    sample: np.ndarray
    lag: int

    @classmethod
    def of(cls, rate: float | None, lag_s: float, dt: float, n_steps: int) -> Timing:
        lag = round(lag_s / dt)
        if rate is None:
            return cls(np.arange(n_steps + 1), lag)
        count = int(np.floor(n_steps * dt * rate + 1e-9)) + 1
        return cls(np.unique(np.round(np.arange(count) / (rate * dt)).astype(np.int64)), lag)

    @property
    def deliver(self) -> np.ndarray:
        return self.sample + self.lag


@lru_cache(maxsize=64)  # a pure function of its numbers, asked once per law and certificate of a network
def sample_period(rate: float | None, dt: float, limit: int) -> int | None:
    """Steps after which the sampling instants of ``rate`` repeat (None: not within ``limit``).

    ``1 / (rate · dt)`` steps per sample is rationalised (``a / b``: ``b`` samples in ``a`` steps),
    then checked on the instants :class:`Timing` itself produces, since rounding ties can double it.
    """
    if rate is None:
        return 1
    a = Fraction(1.0 / (rate * dt)).limit_denominator(limit).numerator
    for period in (a, 2 * a):
        if period > limit:
            return None
        s = Timing.of(rate, 0.0, dt, 4 * period).sample
        first = s[s < 2 * period]
        if np.array_equal(first + 2 * period, s[(s >= 2 * period) & (s < 4 * period)]):
            return period
    return None


@dataclass(frozen=True)
class Events:
    """Sampling and delivery instants of the sensing and the comms over ``n_steps`` grid steps.

    Attributes
    ----------
    sensing, comms : Timing or None
        None when that signal is continuous and exact.
    n_steps : int
    """

    sensing: Timing | None
    comms: Timing | None
    n_steps: int

    @classmethod
    def of(cls, sensing, comms, dt: float, n_steps: int) -> Events:
        """From :class:`~uuvsynth.io.scenario.SensingSettings` and :class:`~uuvsynth.io.scenario.CommsSettings`."""
        return cls(None if sensing.ideal else Timing.of(sensing.rate, sensing.latency, dt, n_steps),
                   None if comms.ideal else Timing.of(comms.rate, comms.delay, dt, n_steps), n_steps)

    @property
    def active(self) -> bool:
        return self.sensing is not None or self.comms is not None

    @cached_property
    def _sets(self) -> dict[str, set]:
        sets = {}
        for timing, (sample, deliver) in ((self.sensing, (SENSE, SENSED)), (self.comms, (SEND, RECEIVED))):
            sets[sample] = set() if timing is None else set(timing.sample.tolist())
            sets[deliver] = set() if timing is None else set(timing.deliver.tolist())
        return sets

    def at(self, k: int) -> tuple[str, ...]:
        """The actions at grid index ``k``, in the order they are taken."""
        return tuple(a for a in ORDER if k in self._sets[a])

    @property
    def instants(self) -> np.ndarray:
        """Grid indices (≤ n_steps) where a held input may change."""
        out = [np.zeros(0, dtype=np.int64)]
        for timing in (self.sensing, self.comms):
            if timing is not None:
                out += [timing.sample, timing.deliver[timing.deliver <= self.n_steps]]
        return np.unique(np.concatenate(out))


def predicted(p, v, age):
    """A timestamped packet's position predicted over its ``age`` (s): ``p + v · age``, the velocity as sent."""
    return p + v * age


class Medium(Protocol):
    """What an :class:`Interpreter` acts on: the fleet's arrays in the simulator, columns of a lifted
    matrix in the certificate.

    Attributes
    ----------
    queues : dict of str to deque
        The samples in flight per signal (``SENSING``, ``COMMS``), oldest first: the interpreter
        appends and takes; a medium may fill them (a lifted state's samples in flight) or reset them.
    """

    queues: dict

    def sample(self, signal: str, k: int):
        """The sample of ``signal`` taken at grid index ``k`` (a measurement, or a broadcast packet)."""

    def deliver(self, signal: str, value, age: float, k: int) -> None:
        """``value``, sampled ``age`` seconds ago, reaches the receivers at ``k``: what they hold from now on
        (a lossy medium keeps the last one received where a packet is lost)."""

    def hold(self, signal: str, value) -> None:
        """The receivers hold ``value`` as it is: the start-up hold of a signal's first sample."""


class Interpreter:
    """The event model carried out on a :class:`Medium`, action by action (module docstring).

    Parameters
    ----------
    events : Events
    medium : Medium
    dt : float
        Grid step (s): ages of deliveries.
    running : bool
        The signals were sampled before the first index this interpreter sees (a lifted window that
        starts after every lag): no start-up hold.
    """

    def __init__(self, events: Events, medium, dt: float, running: bool = False):
        self.medium, self.dt = medium, dt
        self.lag = {SENSING: None if events.sensing is None else events.sensing.lag,
                    COMMS: None if events.comms is None else events.comms.lag}
        self.events = events
        self.started = {SENSING: running, COMMS: running}
        for signal in (SENSING, COMMS):
            medium.queues.setdefault(signal, deque())

    def at(self, k: int) -> bool:
        """Carry out the actions at grid index ``k``; True if what the receivers hold changed."""
        return self.act(self.events.at(k), k)

    def act(self, actions: tuple[str, ...], k: int) -> bool:
        """Carry out ``actions`` (those of index ``k``, in order); True if a held value changed."""
        changed, medium = False, self.medium
        for action in actions:
            signal = SIGNAL[action]
            queue = medium.queues[signal]
            if action in SAMPLES:
                value = medium.sample(signal, k)
                queue.append(value)
                if not self.started[signal]:  # the start-up hold: the first sample, at once
                    self.started[signal] = True
                    medium.hold(signal, value)
                    changed = True
            else:
                medium.deliver(signal, queue.popleft(), self.lag[signal] * self.dt, k)
                changed = True
        return changed


def hyper_period(topology, sensing, comms, dt: float, limit: int) -> tuple[int, dict[str, int | None]]:
    """Steps of the least common multiple of the schedule, sampling and broadcast periods.

    Returns the hyper-period (0 when it exceeds ``limit`` steps) and each part's own period
    (None when that part alone does not repeat within ``limit``).
    """
    parts = {"schedule": schedule_steps(topology, dt),
             "verify.sensing.rate": None if sensing.ideal else sample_period(sensing.rate, dt, limit),
             "verify.comms.rate": None if comms.ideal else sample_period(comms.rate, dt, limit)}
    if (not sensing.ideal and parts["verify.sensing.rate"] is None) or (
            not comms.ideal and parts["verify.comms.rate"] is None):
        return 0, parts
    period = lcm(*(p for p in parts.values() if p is not None))
    return (period if period <= limit else 0), parts


@dataclass(frozen=True)
class Links:
    """The physical links of the fleet: directed follower links ``recv ← send`` of the union of the
    modes, then one leader link per follower pinned in some mode; per mode, the sparse matrix
    ``W_σ`` (N × links) with ``a_ij`` (``b_i``) where the link is active, zero elsewhere."""

    recv: np.ndarray
    send: np.ndarray
    pins: np.ndarray
    W: tuple

    @property
    def count(self) -> int:
        return self.recv.size + self.pins.size

    @classmethod
    def of(cls, graphs: tuple[Graph, ...], dense: bool = False) -> Links:
        """The links of the modes' graphs; ``W_σ`` as CSR matrices, or NumPy arrays with ``dense``
        (small fleets: no SciPy import on the certificate's path)."""
        n = graphs[0].n
        pairs = np.unique(np.concatenate([np.c_[g.i, g.j] for g in graphs]).reshape(-1, 2), axis=0)
        recv, send = np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]]
        pins = np.flatnonzero(sum(g.b for g in graphs) > 0)
        key = recv * n + send
        W = []
        for g in graphs:
            a = np.zeros(recv.size)
            if g.i.size:  # weight of each active directed link, both directions of every edge
                active = np.searchsorted(np.sort(key), np.r_[g.i * n + g.j, g.j * n + g.i])
                a[np.argsort(key)[active]] = np.r_[g.w, g.w]
            W.append(_matrix(np.r_[a, g.b[pins]], np.r_[recv, pins], np.arange(recv.size + pins.size),
                             (n, recv.size + pins.size), dense))
        return cls(recv, send, pins, tuple(W))

    @property
    def dense(self) -> bool:
        return isinstance(self.W[0], np.ndarray)

    def measured(self):
        """Links × N: the true part of each link's measurement from the positions, ``p_i − p_j``
        (follower links) and ``p_i`` (leader links, relative to a leader at the origin)."""
        n, f = self.W[0].shape[0], self.recv.size
        rows = np.r_[np.arange(f), np.arange(f), f + np.arange(self.pins.size)]
        cols = np.r_[self.recv, self.send, self.pins]
        vals = np.r_[np.ones(f), -np.ones(f), np.ones(self.pins.size)]
        return _matrix(vals, rows, cols, (self.count, n), self.dense)

    def senders(self):
        """Links × N: which follower's packet each link carries (no entry for leader links)."""
        n, f = self.W[0].shape[0], self.recv.size
        return _matrix(np.ones(f), np.arange(f), self.send, (self.count, n), self.dense)

    def gather(self, W, values: np.ndarray) -> np.ndarray:
        """``Σ_links W_σ values`` for each run: values (R, links, m) → (R·N, m)."""
        R, count, m = values.shape
        out = W @ values.transpose(1, 0, 2).reshape(count, R * m)  # (N, R·m)
        return out.reshape(-1, R, m).transpose(1, 0, 2).reshape(-1, m)


def _matrix(vals: np.ndarray, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], dense: bool):
    """A matrix from (value, row, column) triplets, duplicates summed: NumPy or CSR."""
    if dense:
        out = np.zeros(shape)
        np.add.at(out, (rows, cols), vals)
        return out
    import scipy.sparse as sp

    return sp.csr_matrix((vals, (rows, cols)), shape=shape)
