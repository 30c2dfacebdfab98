"""certificate — the network certificate's linear model of one output channel, with held network inputs.

The state ``z = [x; h_s; h_c]`` and its dynamics ``dz/dt = M_σ z`` between two events (the layout is
described in :mod:`uuvsynth.certificate.netcert`). The flows between events are dense exponentials of
the ``(5 + 3) N``-state loop up to ``DENSE_FLOW`` states (about 250 followers); above, the exact
per-follower flow of :class:`_LocalFlow` when sensing and comms are both impaired, else the action of
the sparse exponential (``expm_multiply``).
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
        self._M, self._E, self._pieces, self._local = {}, {}, {}, {}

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
        self._pieces[mode] = pieces
        return self._M[mode]

    def propagate(self, mode: int, steps: int, dt: float, z: np.ndarray) -> np.ndarray:
        """``expm(M_σ · steps · dt) z``: a cached dense exponential, or (large fleets) the exact
        per-follower flow when the loop is local between events, else the sparse exponential's action."""
        if not self.sparse:
            return self.flow(mode, steps, dt) @ z
        if mode not in self._local:
            self.matrix(mode)
            self._local[mode] = _LocalFlow.of(self._pieces[mode], self.n, self.nx, self.nz)
        if self._local[mode] is not None:
            return self._local[mode](steps * dt, z)
        from scipy.sparse.linalg import expm_multiply

        return expm_multiply(self.matrix(mode) * (steps * dt), z)


class _LocalFlow:
    """The exact flow between events of a loop that couples followers only through held inputs.

    With sensing *and* comms impaired, every follower's ``x_i`` (``p, v, p̂, v̂, d̂``) sees its neighbours
    only through the held samples and packets ``h`` (its own estimate is current: ``d̃_i p̂_i``), so
    ``M_σ = [[A_x, A_xh], [0, A_h]]`` where ``A_x``, in follower-major order, is block diagonal with one
    ``b × b`` block ``A_i`` per follower (in the block-major layout: ``b × b`` blocks of diagonal
    matrices), and ``A_h`` is zero, or nilpotent (``q̇_p = q_v``, timestamped packets): ``A_h² = 0``.
    The held inputs then enter ``x`` as ``c(s) = A_xh (h + s A_h h)``, and

    ``x(τ) = Φ(τ) x + Γ₀(τ) A_xh h + Γ₁(τ) A_xh A_h h``,  ``h(τ) = h + τ A_h h``,

    ``Φ = e^{A_i τ}``, ``Γ₀ = ∫₀^τ e^{A_i(τ−s)} ds``, ``Γ₁ = ∫₀^τ e^{A_i(τ−s)} s ds`` from one Van Loan
    exponential of ``[[A_i, I, 0], [0, 0, I], [0, 0, 0]]`` per distinct block and interval length τ
    (followers of equal ``d̃_i`` share one). A product is then two or three sparse products and three
    ``b × b`` blocks per follower (≤ 75 N multiply-adds) per vector, instead of a Krylov exponential of
    the whole (stiff, for gains scaled by 1/λ₀) loop.
    """

    def __init__(self, blocks: np.ndarray, index: np.ndarray, Axh, Ah, n: int, nx: int):
        self.blocks, self.index, self.Axh, self.Ah = blocks, index, Axh, Ah
        self.n, self.nx, self.b = n, nx, nx // n
        self._maps = {}

    @classmethod
    def of(cls, pieces, n: int, nx: int, nz: int) -> _LocalFlow | None:
        """From the generator's ``(rows, columns, block)`` pieces; None when a piece couples
        followers between events (ideal sensing or comms: ``H`` acts on the current state) or the held
        inputs' own dynamics are not nilpotent of order 2."""
        import scipy.sparse as sp

        b = nx // n
        A = np.zeros((n, b, b))
        held = []
        for rows, cols, m in pieces:
            m = sp.csr_matrix(m)
            if cols.start >= nx:
                held.append((rows, cols, m))
                continue
            if rows.start >= nx or (m - sp.diags(m.diagonal())).count_nonzero():
                return None
            A[:, rows.start // n, cols.start // n] += m.diagonal()
        Axh = _assemble([(r, slice(c.start - nx, c.stop - nx), m) for r, c, m in held if r.start < nx], nx, True,
                        ncols=nz - nx)
        Ah = _assemble([(slice(r.start - nx, r.stop - nx), slice(c.start - nx, c.stop - nx), m)
                        for r, c, m in held if r.start >= nx], nz - nx, True)
        if (Ah @ Ah).count_nonzero():
            return None
        blocks, index = np.unique(A.reshape(n, -1), axis=0, return_inverse=True)
        return cls(blocks.reshape(-1, b, b), index.ravel(), Axh, Ah if Ah.count_nonzero() else None, n, nx)

    def _map(self, tau: float) -> np.ndarray:
        """``[Φ, Γ₀, Γ₁]`` per follower, shape (3, N, b, b)."""
        if tau not in self._maps:
            k, b = self.blocks.shape[0], self.b
            big = np.zeros((k, 3 * b, 3 * b))
            big[:, :b, :b] = self.blocks
            big[:, :b, b:2 * b] = big[:, b:2 * b, 2 * b:] = np.eye(b)
            E = expm(big * tau)
            self._maps[tau] = np.stack([E[:, :b, j * b:(j + 1) * b] for j in range(3)])[:, self.index]
        return self._maps[tau]

    def __call__(self, tau: float, z: np.ndarray) -> np.ndarray:
        Phi, G0, G1 = self._map(tau)
        x, h = z[:self.nx], z[self.nx:]
        x_new = self._apply(Phi, x) + self._apply(G0, self.Axh @ h)
        if self.Ah is not None:
            dh = self.Ah @ h
            x_new += self._apply(G1, self.Axh @ dh)
            h = h + tau * dh
        return np.concatenate([x_new, h])

    def _apply(self, F: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Per-follower (b, b) blocks on block-major rows ``x`` (b N, k)."""
        X = x.reshape(self.b, self.n, -1)
        return np.einsum("iab,bik->aik", F, X).reshape(x.shape)


def _assemble(pieces, size: int, sparse: bool, ncols: int | None = None):
    """Sum of ``(rows, columns, block)`` pieces into a (size, ncols or size) matrix, NumPy or CSR."""
    shape = (size, size if ncols is None else ncols)
    if not sparse:
        out = np.zeros(shape)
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
    if not r:
        return sp.csr_matrix(shape)
    return sp.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=shape)


def _dense(M) -> np.ndarray:
    return M if isinstance(M, np.ndarray) else M.toarray()


def _links(graphs) -> Links:
    """The fleet's links (:class:`uuvsynth.certificate.events.Links`), as NumPy arrays for fleets held dense."""
    return Links.of(tuple(graphs), dense=graphs[0].dense)
