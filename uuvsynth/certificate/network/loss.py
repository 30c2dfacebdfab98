"""certificate.network — mean-square stability of the network loop under per-packet Bernoulli loss."""

from __future__ import annotations

import numpy as np

from ...lmi.channel import Gains
from ..events import COMMS, SENSING, predicted
from ..radius import arnoldi_radius
from .model import DENSE_FLOW, as_dense
from .period import Columns, PeriodMap, lifted

MEAN_SQUARE_LIMIT = 400  # lifted states up to which the second-moment map (their square) is computed
MEAN_SQUARE_BUDGET = 5.0  # s for ARPACK on the second-moment map ...
MEAN_SQUARE_BASIS = 200  # ... in a Krylov basis of this many vectors (near zero loss its leading eigenvalues cluster)


class _Cuts(Columns):
    """The window on the columns of the identity, cut at each lossy delivery into the steps of
    :class:`_Moments`: the deterministic map up to the delivery, then the delivery's moment map."""

    def __init__(self, op: _Moments, Z: np.ndarray):
        super().__init__(op.m, Z[:op.m.nz], op.period.split(Z))
        self.op, self.steps = op, []

    def deliver(self, signal: str, value: np.ndarray, age: float, k: int) -> None:
        if signal == SENSING:
            return super().deliver(signal, value, age, k)
        T = self.stacked([value])  # the map so far; the packet delivered is the comms queue's head
        head = self.m.nz + len(self.queues[SENSING]) * self.m.ms
        self.steps += [("map", T), ("loss",) + self.op.delivery(T.shape[0], head, age)]
        rest = np.eye(T.shape[0] - self.op.mc)  # after the delivery: the identity on what is left
        fs, fc = len(self.queues[SENSING]), len(self.queues[COMMS])
        nz, ms, mc = self.m.nz, self.m.ms, self.op.mc
        self.z = rest[:nz]
        self.queues[SENSING].clear()
        self.queues[SENSING].extend(np.split(rest[nz:nz + fs * ms], fs) if fs else [])
        self.queues[COMMS].clear()
        self.queues[COMMS].extend(np.split(rest[nz + fs * ms:], fc) if fc else [])
        assert rest.shape[0] == nz + fs * ms + fc * mc  # noqa: S101 — the layout closes


class _Moments:
    """The second-moment map ``X ↦ E[A X Aᵀ]`` of one window under independent per-link loss.

    The lifted vector is ``[z; sensing samples in flight; broadcasts in flight]``, oldest first; the
    window, carried out by the event model's interpreter on the columns of the identity, is cut at
    each lossy delivery. A delivery sets each follower link's packet with probability
    ``q = 1 − loss`` (one draw per link per delivery, as verify draws it):
    ``h_l ← θ_l S pkt + (1 − θ_l) h_l``, so ``E[A X Aᵀ] = Ā X Āᵀ + q (1 − q) Σ_l E_l X E_lᵀ``.
    """

    def __init__(self, period: PeriodMap, loss: float):
        self.period, self.m, self.dt, self.q = period, period.m, period.dt, 1.0 - loss
        self.mc = 2 * self.m.n  # a broadcast: every sender's [q_p; q_v]
        self.size = period.m.nz + period.w.in_flight[0] * self.m.ms + period.w.in_flight[1] * self.mc
        L, n = self.m.mh, self.m.n
        S = as_dense(self.m.links.senders())[:L]  # link ← its sender
        self.spread = np.block([[S, np.zeros((L, n))], [np.zeros((L, n)), S]])  # pkt (2N) → per link (2L)
        link = np.arange(2 * L) % L
        self.same_link = link[:, None] == link[None, :]  # a packet's p and v share the link's draw
        cuts = period.walk(_Cuts(self, np.eye(self.size)))
        self.steps = cuts.steps + [("map", cuts.stacked())]

    def __call__(self, X: np.ndarray) -> np.ndarray:
        c = self.q * (1 - self.q)
        for step in self.steps:
            if step[0] == "map":
                X = step[1] @ X @ step[1].T
            else:
                _, A, G, B = step
                X = A @ X @ A.T + c * (B @ ((G @ X @ G.T) * self.same_link) @ B.T)
        return X

    def delivery(self, dim: int, head: int, age: float):
        """``Ā`` (the mean map, the packet's rows removed), ``G`` (what a delivered packet changes on
        each link) and ``B`` (the links' rows in the result) of a delivery of the broadcast at ``head``."""
        m = self.m
        hc = m.held_packets
        eye = np.eye(dim)
        new = self.spread @ eye[head:head + self.mc]
        if m.extrapolate:  # each packet predicted over its age at delivery
            L = m.mh
            new[:L] = predicted(new[:L], new[L:], age)
        G = new - eye[hc]
        A = eye.copy()
        A[hc] += self.q * G
        keep = np.delete(np.arange(dim), np.arange(head, head + self.mc))
        return A[keep], G, eye[keep][:, hc]


def mean_square_radius(topology, graphs, gains: Gains, settings=None, budget: float = MEAN_SQUARE_BUDGET
                       ) -> float | None:
    """Spectral radius (per hyper-period) of the DESO loop's second-moment map under the declared
    per-packet loss: mean-square stable iff below 1 (``E‖x‖²`` shrinks by it per period).

    None when there is no loss, the lifted state exceeds ``MEAN_SQUARE_LIMIT`` or ARPACK does not
    converge within ``budget`` s (then loss is covered by Monte-Carlo only). Near zero loss the
    map's leading eigenvalues cluster (products of the loop's own) and ARPACK slows down.
    """
    s = settings or topology.verify
    if s.comms.ideal or not s.comms.loss:
        return None
    period = lifted(topology, graphs, gains, s, "deso", per_link=True)
    if period.size > MEAN_SQUARE_LIMIT or period.m.nz > DENSE_FLOW:
        return None
    op = _Moments(period, s.comms.loss)
    D = op.size

    def matvec(x):
        X = x.reshape(D, D)
        return op((X + X.T) / 2).ravel()  # the map keeps symmetric matrices symmetric

    return arnoldi_radius(matvec, D * D, v0=np.eye(D).ravel(), basis=MEAN_SQUARE_BASIS, budget=budget).rho
