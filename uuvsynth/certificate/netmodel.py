"""certificate — the network certificate's linear model of one output channel, with held network inputs.

The state ``z = [x; h_s; h_c]`` and its dynamics ``dz/dt = M_σ z`` between two events (the layout is
described in :mod:`uuvsynth.certificate.netcert`). The flows between events are dense exponentials of
the ``(5 + 3) N``-state loop up to ``DENSE_FLOW`` states (about 250 followers), the action of the
sparse exponential above.
"""

from __future__ import annotations

import numpy as np

from ..lmi.channel import Gains, expm
from .events import Links

DENSE_FLOW = 2000  # states of the loop between events (≤ 8 per follower) up to which flows are dense expm


class _Model:
    """State layout and continuous dynamics of one law with held network inputs (module docstring).

    ``z = [x; h_s; h_c]``: ``x`` block-major (``p, v, p̂, v̂, d̂`` under (57), ``p, v`` under (101)),
    each block N long; ``h_s`` the held sensed positions (N, when sensing is impaired); ``h_c`` the
    held packets ``[q_p; q_v]`` (2N, when comms are impaired).
    """

    def __init__(self, graphs, links: Links, gains: Gains, law: str, sensed: bool, comms: bool,
                 extrapolate: bool = False, noise: bool = False, per_link: bool = False):
        self.n = n = graphs[0].n
        # Held packets per sender (every link of a sender holds the same packet), or per follower link
        # (packet loss: each link keeps its own last packet).
        self.per_link = per_link and comms
        self.mh = links.recv.size if self.per_link else n
        self.extrapolate = extrapolate and comms
        self.deso = law == "deso"
        self.nx = (5 if self.deso else 2) * n
        self.sensed, self.comms = sensed, comms
        # With noise, each held sample carries one noise value per link after the positions (h_s = [p; n]).
        self.noise_links = links.count if (noise and sensed) else 0
        self.ms = (n + self.noise_links) if sensed else 0
        self.s0 = self.nx
        self.c0 = self.nx + self.ms
        self.nz = self.c0 + (2 * self.mh if comms else 0)
        self.gains = gains
        self.graphs, self.links = graphs, links
        self.sparse = self.nz > DENSE_FLOW  # flows as the action of a sparse exponential
        self._M, self._E = {}, {}

    def flow(self, mode: int, steps: int, dt: float) -> np.ndarray:
        """``expm(M_σ · steps · dt)``, cached (the margins' scans reuse them across networks)."""
        key = (mode, steps, dt)
        if key not in self._E:
            self._E[key] = expm(self.matrix(mode) * (steps * dt))
        return self._E[key]

    def block(self, k: int) -> slice:
        return slice(k * self.n, (k + 1) * self.n)

    @property
    def sample_rows(self) -> slice:
        """Rows of z a sensing sample takes: the positions p."""
        return self.block(0)

    @property
    def packet_rows(self) -> slice:
        """Rows of z a broadcast takes: ``[p̂, v̂]`` under (57), ``[p, v]`` under (101)."""
        return slice(2 * self.n, 4 * self.n) if self.deso else slice(0, 2 * self.n)

    def matrix(self, mode: int):
        """``dz/dt = M_σ z`` (held rows zero), shape (nz, nz): NumPy, or CSR when ``sparse``."""
        if mode in self._M:
            return self._M[mode]
        n, g, W, sparse = self.n, self.graphs[mode], self.links.W[mode], self.sparse
        if sparse:
            import scipy.sparse as sp

            H = sp.csr_matrix(g.H)
            Dt, eye = sp.diags(H.diagonal()), sp.identity(n, format="csr")  # d̃_i = degree + b_i
        else:
            H = g.dense_H()
            Dt, eye = np.diag(np.diag(H)), np.eye(n)
            W = _dense(W)
        if not self.comms:
            R = None
        elif self.per_link:
            R = W[:, :self.mh]  # Σ_j a_ij q_ij over each follower link's own packet
        else:
            R = W @ self.links.senders()  # Σ_j a_ij q_j (the leader's q_0 = 0)
        Y = W @ self.links.measured() if self.sensed else None  # Σ_j a_ij m_ij + b_i m_i0
        b, mh = self.block, self.mh
        hp, hv = slice(self.c0, self.c0 + mh), slice(self.c0 + mh, self.c0 + 2 * mh)
        own_p, own_v = (b(2), b(3)) if self.deso else (b(0), b(1))
        # Each row block is a list of (columns, matrix): linear combinations of the state's blocks.
        rel_p = [(own_p, Dt), (hp, -R)] if self.comms else [(own_p, H)]
        rel_v = [(own_v, Dt), (hv, -R)] if self.comms else [(own_v, H)]
        y = [(slice(self.s0, self.s0 + n), Y)] if self.sensed else [(b(0), H)]
        if self.noise_links:  # Σ_links W_σ n: each link's held noise, weighted by the mode using it
            y.append((slice(self.s0 + n, self.s0 + self.ms), W))

        def times(c: float, terms):
            return [(cols, c * m) for cols, m in terms]

        k1, k2 = self.gains.K_s if self.deso else self.gains.baseline_K_s
        rows = {0: [(b(1), eye)]}  # ṗ = v
        if self.deso:
            l1, l2, l3 = self.gains.L_s
            u = times(k1, rel_p) + times(k2, rel_v) + [(b(4), -eye)]  # (57)
            zeta = rel_p + times(-1.0, y)  # (56)
            rows[1] = u  # (49), d = 0
            rows[2] = [(b(3), eye)] + times(-l1, zeta)  # (55)
            rows[3] = [(b(4), eye)] + u + times(-l2, zeta)
            rows[4] = times(-l3, zeta)
        else:
            rows[1] = times(k1, y) + times(k2, rel_v)  # (101)
        pieces = [(b(k), cols, m) for k, terms in rows.items() for cols, m in terms]
        if self.extrapolate:  # timestamped packets: the held positions move with the held velocities
            pieces.append((hp, hv, eye if mh == n else (sp.identity(mh) if sparse else np.eye(mh))))
        self._M[mode] = _assemble(pieces, self.nz, sparse)
        return self._M[mode]

    def propagate(self, mode: int, steps: int, dt: float, z: np.ndarray) -> np.ndarray:
        """``expm(M_σ · steps · dt) z``: a cached dense exponential, or its action (large fleets)."""
        if not self.sparse:
            return self.flow(mode, steps, dt) @ z
        from scipy.sparse.linalg import expm_multiply

        return expm_multiply(self.matrix(mode) * (steps * dt), z)


def _assemble(pieces, size: int, sparse: bool):
    """Sum of ``(rows, columns, block)`` pieces into a (size, size) matrix, NumPy or CSR."""
    if not sparse:
        out = np.zeros((size, size))
        for rows, cols, m in pieces:
            out[rows, cols] += _dense(m)
        return out
    import scipy.sparse as sp

    r, c, v = [], [], []
    for rows, cols, m in pieces:
        coo = sp.coo_matrix(m)
        r.append(coo.row + rows.start)
        c.append(coo.col + cols.start)
        v.append(coo.data)
    return sp.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=(size, size))


def _dense(M) -> np.ndarray:
    return M if isinstance(M, np.ndarray) else M.toarray()


def _links(graphs) -> Links:
    """The fleet's links (:class:`uuvsynth.certificate.events.Links`), as NumPy arrays for fleets held dense."""
    return Links.of(tuple(graphs), dense=graphs[0].dense)
