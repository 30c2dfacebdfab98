"""certificate — mean-square stability of the network loop under per-packet Bernoulli loss."""

from __future__ import annotations

import numpy as np

from ..lmi.channel import Gains
from .events import SEND, SENSE, SENSED
from .netmodel import DENSE_FLOW, _dense, _links, _Model
from .netperiod import _arpack, _Window, _window, certified_period

MEAN_SQUARE_LIMIT = 400  # lifted states up to which the second-moment map (their square) is computed
MEAN_SQUARE_BUDGET = 5.0  # s for ARPACK on the second-moment map ...
MEAN_SQUARE_BASIS = 200  # ... in a Krylov basis of this many vectors (its Perron root is real: k = 1)


class _Moments:
    """The second-moment map ``X ↦ E[A X Aᵀ]`` of one window under independent per-link loss.

    The lifted vector is ``[z; sensing samples in flight; broadcasts in flight]``, oldest first;
    each action is an explicit matrix on it. A delivery sets each follower link's packet with
    probability ``q = 1 − loss`` (one draw per link per delivery, as verify draws it):
    ``h_l ← θ_l S pkt + (1 − θ_l) h_l``, so ``E[A X Aᵀ] = Ā X Āᵀ + q (1 − q) Σ_l E_l X E_lᵀ``.
    """

    def __init__(self, model: _Model, window: _Window, dt: float, loss: float):
        self.m, self.w, self.dt, self.q = model, window, dt, 1.0 - loss
        self.mc = 2 * model.n  # a broadcast: every sender's [q_p; q_v]
        self.size = model.nz + window.in_flight[0] * model.ms + window.in_flight[1] * self.mc
        L, n = model.mh, model.n
        S = _dense(model.links.senders())[:L]  # link ← its sender
        self.spread = np.block([[S, np.zeros((L, n))], [np.zeros((L, n)), S]])  # pkt (2N) → per link (2L)
        link = np.arange(2 * L) % L
        self.same_link = link[:, None] == link[None, :]  # a packet's p and v share the link's draw

        self.steps = self._compile()

    def _compile(self) -> list:
        """The window as ``("map", T)`` (deterministic actions and flows, composed) and
        ``("loss", Ā, G, B)`` (a lossy delivery) steps, each on the lifted vector of its moment."""
        m, (fs, fc) = self.m, self.w.in_flight
        ms, nz = m.ms, m.nz
        steps, T = [], np.eye(self.size)
        for actions, mode, length in self.w.segments:
            for action in actions:
                dim = T.shape[0]
                if action == SENSE:  # insert the positions after the last sensing sample
                    at = nz + fs * ms
                    A = np.insert(np.eye(dim), [at] * m.n, np.eye(dim)[m.sample_rows], axis=0)
                    fs += 1
                elif action == SENSED:
                    A = np.delete(np.eye(dim), np.s_[nz:nz + ms], axis=0)
                    A[m.s0:m.s0 + ms] = np.eye(dim)[nz:nz + ms]
                    fs -= 1
                elif action == SEND:
                    A = np.vstack([np.eye(dim), np.eye(dim)[m.packet_rows]])
                    fc += 1
                else:
                    steps.append(("map", T))
                    steps.append(("loss",) + self._delivery(dim, nz + fs * ms))
                    T = np.eye(dim - self.mc)
                    fc -= 1
                    continue
                T = A @ T
            F = np.eye(T.shape[0])
            F[:nz, :nz] = m.flow(mode, length, self.dt)
            T = F @ T
        steps.append(("map", T))
        return steps

    def __call__(self, X: np.ndarray) -> np.ndarray:
        c = self.q * (1 - self.q)
        for step in self.steps:
            if step[0] == "map":
                X = step[1] @ X @ step[1].T
            else:
                _, A, G, B = step
                X = A @ X @ A.T + c * (B @ ((G @ X @ G.T) * self.same_link) @ B.T)
        return X

    def _delivery(self, dim: int, head: int):
        """``Ā`` (the mean map, the packet's rows removed), ``G`` (what a delivered packet changes on
        each link) and ``B`` (the links' rows in the result) of a delivery of the broadcast at ``head``."""
        m = self.m
        hc = slice(m.c0, m.c0 + 2 * m.mh)
        eye = np.eye(dim)
        new = self.spread @ eye[head:head + self.mc]
        if m.extrapolate:  # predicted over its age at delivery: p + v · lag
            L = m.mh
            new[:L] += (self.w.comms_lag * self.dt) * new[L:]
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
    period = certified_period(topology, s)
    window = _window(topology, s.sensing, s.comms, s.dt, period)
    model = _Model(tuple(graphs), _links(graphs), gains, "deso", not s.sensing.ideal, True, s.comms.extrapolate,
                   per_link=True)
    op = _Moments(model, window, s.dt, s.comms.loss)
    if op.size > MEAN_SQUARE_LIMIT or model.nz > DENSE_FLOW:
        return None
    D = op.size

    def matvec(x):
        X = np.real(x).reshape(D, D)
        return op((X + X.T) / 2).ravel()  # the map keeps symmetric matrices symmetric

    return _arpack(matvec, D * D, budget, np.eye(D).ravel(), basis=MEAN_SQUARE_BASIS)[0]
