"""sim — a real acoustic network: sampled, noisy, late sensing and delayed, lossy communication.

Both impairments are a signal that is *sampled* at instants ``t_k`` (every ``1/rate`` s, snapped to
the time grid; every step when the rate is continuous but a delay is asked), *delivered* a fixed
lag later (latency, delay; rounded to whole steps) and *held* by the receiver until the next
delivery.

Sensing (``verify.sensing``)
    Every directed link ``i ← j`` of the union of the modes, and ``i ← leader`` for every follower
    pinned in some mode, is measured at each sample: ``m_ij = p_i − p_j + n_ij`` with independent
    Gaussian noise per link and per sample (σ on x, y, z; σ_angle on θ, ψ). The active mode decides
    which measurements are used: ``y_i = Σ_j a_ij m_ij + b_i m_i0``. Because the true part is linear,
    only the fleet's positions and one noise draw per link are stored per sample.

Communication (``verify.comms``)
    At each broadcast every follower sends ``[p̂_j, v̂_j]`` (the comparison law (101): ``[p_j, v_j]``)
    and the leader ``[p_0, v_0]``. Each packet on each directed link is lost with probability
    ``loss`` (one random mask per delivery instant over all links); the receiver keeps the last
    packet it got: ``rx_i = Σ_j a_ij q_j^rx + b_i q_0^rx``. With ``extrapolate`` each packet carries
    its send time and the receiver predicts its position to the present, ``p + v · (t − t_sent)``
    (the leader's ``p_0 + v_0 · age`` is then exact); velocities are used as received.

What happens at each instant (samples in flight, deliveries, the start-up hold: before the first
delivery every vehicle holds the sample of the initial state) is the event model's one interpreter,
:class:`uuvsynth.certificate.events.Interpreter`; this module supplies what it acts on. The noise and the
loss draw from their own seeded streams, one per realisation (shared by that realisation's model ×
law runs), so switching them on changes neither the initial state nor each other.
"""

from __future__ import annotations

import numpy as np

from ..certificate.events import COMMS, SENSING, Events, Interpreter, Links, predicted
from ..graph.topology import Graph
from ..io.scenario import CommsSettings, SensingSettings
from .closedloop import ClosedLoop, Held

NOISE_STREAM, LOSS_STREAM = 1, 2  # spawn keys of the seeded streams (0 is the initial state)


def stream(seed: int, key: int) -> np.random.Generator:
    """The seeded random stream ``key`` of a realisation (independent of the others)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))


class Network:
    """Held network inputs of a stacked fleet, updated at their sampling and delivery instants: the
    :class:`~uuvsynth.certificate.events.Medium` of the simulator (arrays over the whole fleet).

    Parameters
    ----------
    sensing, comms : SensingSettings, CommsSettings
    graphs : tuple of Graph
    loop : ClosedLoop
        The right-hand side the held inputs feed (its H products and row layout).
    realisation : ndarray of int, shape (R,)
        Index into ``seeds`` of each run.
    seeds : sequence of int
        Seed of each realisation.
    dt : float
    n_steps : int
    """

    def __init__(self, sensing: SensingSettings, comms: CommsSettings, graphs: tuple[Graph, ...], loop: ClosedLoop,
                 realisation: np.ndarray, seeds, dt: float, n_steps: int):
        self.loop, self.realisation, self.n_modes = loop, np.asarray(realisation), len(graphs)
        self.links = Links.of(graphs, dense=graphs[0].dense)  # small fleets: NumPy products, no CSR overhead
        self.schedule = Events.of(sensing, comms, dt, n_steps)
        self.sensing, self.comms = self.schedule.sensing, self.schedule.comms
        self.scale = np.array([sensing.noise] * 3 + [sensing.angle_noise] * 2)
        self.noisy = bool(self.scale.any())
        self.loss, self.extrapolate, self.dt = comms.loss, comms.extrapolate, dt
        self.t_ref = None  # time of the last change of a held input
        self.noise_rng = [stream(s, NOISE_STREAM) for s in seeds]
        self.loss_rng = [stream(s, LOSS_STREAM) for s in seeds]
        self._cache: dict[int, Held] = {}
        self.sent = self.lost = 0  # packets over the follower and leader links, for the record
        self.events = self.schedule.instants  # grid indices where a held input may change
        self._sent_rows = np.arange(loop.rows)[:, None]
        self._sent_components = np.repeat([law.sent for law in loop.laws], loop.n, axis=0)  # (rows, 2)
        self.queues: dict = {}
        self.holding: dict[str, tuple] = {}  # what the receivers hold, per signal
        self.interpreter = Interpreter(self.schedule, self, dt)
        self._now: tuple[np.ndarray, np.ndarray] | None = None  # the fleet state and leader output at the event

    @property
    def active(self) -> bool:
        return self.schedule.active

    @property
    def sensed(self) -> tuple[np.ndarray, ...] | None:
        """The held measurement: fleet positions, leader output and per-link noise at its sample."""
        return self.holding.get(SENSING)

    @property
    def received(self) -> np.ndarray | None:
        """The last packet received on each link, (R, links, 10): ``[p, v]`` of its sender."""
        held = self.holding.get(COMMS)
        return None if held is None else held[0]

    # --- what the interpreter acts on --------------------------------------------------------

    def sample(self, signal: str, k: int) -> tuple[np.ndarray, ...]:
        X, p0 = self._now
        return self._measure(X, p0) if signal == SENSING else self._packets(X, k * self.dt, p0)

    def deliver(self, signal: str, value: tuple[np.ndarray, ...], age: float, k: int) -> None:
        self.holding[signal] = value if signal == SENSING else self._receive(*value)

    def hold(self, signal: str, value: tuple[np.ndarray, ...]) -> None:
        self.holding[signal] = value

    # --- sensing ---------------------------------------------------------------------------------

    def _measure(self, X: np.ndarray, p0: np.ndarray) -> tuple[np.ndarray, ...]:
        noise = np.zeros((len(self.noise_rng), self.links.count, 5))
        if self.noisy:
            for draw, rng in zip(noise, self.noise_rng):
                rng.standard_normal(out=draw)
            noise *= self.scale
        return X[:, :, 0].copy(), p0.copy(), noise

    def _sensed_sum(self, mode: int) -> np.ndarray:
        p, p0, noise = self.sensed
        loop = self.loop
        true = loop.apply(mode, p) - loop.b[mode] * p0  # Σ_j a_ij (p_i − p_j) + b_i (p_i − p_0) at the sample
        return true + self.links.gather(self.links.W[mode], noise[self.realisation])

    # --- communication ---------------------------------------------------------------------------

    def _packets(self, X: np.ndarray, t: float, p0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per link, the sender's packet (follower links) or the leader's, and its send time ``t``."""
        loop, f = self.loop, self.links.recv.size
        packets = np.empty((loop.R, self.links.count, 10))
        if loop.n_non:
            p_sel = np.where(loop.deso, X[:, :, 2], X[:, :, 0])
            v_sel = np.where(loop.deso, X[:, :, 3], loop.velocity(X))
            msg = np.concatenate([p_sel, v_sel], axis=1)
        else:  # linear rows: what each row's law sends (components 2, 3 under (57), 0, 1 under (101))
            msg = X[self._sent_rows, :, self._sent_components]  # (rows, 2, 5)
        packets[:, :f] = msg.reshape(loop.R, loop.n, 10)[:, self.links.send]
        packets[:, f:, :5], packets[:, f:, 5:] = p0, loop.leader.v(t)
        return packets, np.full(packets.shape[:2], t)

    def _receive(self, packets: np.ndarray, t_sent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the receivers hold once ``packets`` arrive: each lost one keeps the last one received."""
        if self.loss == 0:
            return packets, t_sent
        draws = np.empty((len(self.loss_rng), self.links.count))
        for row, rng in zip(draws, self.loss_rng):
            rng.random(out=row)
        masks = draws >= self.loss
        self.sent += masks.size
        self.lost += masks.size - int(np.count_nonzero(masks))
        lost = ~masks[self.realisation]
        rx, t_rx = self.holding[COMMS]
        packets[lost], t_sent[lost] = rx[lost], t_rx[lost]  # a lost packet: the receiver keeps the last one
        return packets, t_sent

    def _received_sum(self, mode: int) -> tuple[np.ndarray, np.ndarray]:
        rx, t_sent = self.holding[COMMS]
        if self.extrapolate:  # each packet predicted to the last event over its own age
            rx = np.concatenate([predicted(rx[:, :, :5], rx[:, :, 5:], (self.t_ref - t_sent)[:, :, None]),
                                 rx[:, :, 5:]], axis=2)
        both = self.links.gather(self.links.W[mode], rx)
        return both[:, :5], both[:, 5:]

    # --- events ----------------------------------------------------------------------------------

    def update(self, k: int, X: np.ndarray, p0: np.ndarray) -> bool:
        """Take the samples and deliveries due at grid index ``k``; True if a held input changed."""
        self._now = X, p0
        changed = self.interpreter.at(k)
        self._now = None
        if changed:
            self._cache.clear()
            self.t_ref = k * self.dt
        return changed

    def held(self, mode: int) -> Held | None:
        """The held inputs under ``mode`` (None when the network is ideal)."""
        if not self.active:
            return None
        if mode not in self._cache:
            y = None if self.sensing is None else self._sensed_sum(mode)
            rx_p, rx_v = (None, None) if self.comms is None else self._received_sum(mode)
            t_ref = self.t_ref if self.extrapolate and self.comms is not None else None
            self._cache[mode] = Held(y, rx_p, rx_v, t_ref)
        return self._cache[mode]
