"""certificate.network — the linear model of one output channel with held network inputs.

The state ``z = [x; h_s; h_c]`` (:class:`LoopModel`) and its dynamics ``dz/dt = M_σ z`` between two
events, built from the laws' one definition (:mod:`uuvsynth.lmi.laws`) on matrices over ``z``. The
flows between events are dense exponentials of the ``(5 + 3) N``-state loop up to ``DENSE_FLOW``
states (about 250 followers); above, the exact per-follower flow of :class:`LocalFlow` when sensing
and comms are both impaired, else the action of the sparse exponential (``expm_multiply``).
"""

from __future__ import annotations

import numpy as np

from ...lmi.channel import Gains, expm
from ...lmi.laws import Law, innovation, observer_rates
from ..events import Links

DENSE_FLOW = 2000  # states of the loop between events (≤ 8 per follower) up to which flows are dense expm


def fleet_links(graphs) -> Links:
    """The fleet's links (:class:`uuvsynth.certificate.events.Links`), as NumPy arrays for fleets held dense."""
    return Links.of(tuple(graphs), dense=graphs[0].dense)


class LoopModel:
    """State layout and continuous dynamics of one law with held network inputs.

    ``z = [x; h_s; h_c]``: ``x`` block-major (``p, v, p̂, v̂, d̂`` under (57), ``p, v`` under (101)),
    each block N long; ``h_s`` the held sensed positions (N, when sensing is impaired), followed by
    one held noise value per link when ``noise``; ``h_c`` the held packets ``[q_p; q_v]`` (per
    sender, 2N, when comms are impaired; per follower link with ``per_link``: under loss each link
    keeps its own last packet).
    """

    def __init__(self, graphs, links: Links, gains: Gains, law: Law, sensed: bool, comms: bool,
                 extrapolate: bool = False, noise: bool = False, per_link: bool = False):
        self.n = n = graphs[0].n
        self.per_link = per_link and comms
        self.mh = links.recv.size if self.per_link else n
        self.extrapolate = extrapolate and comms
        self.law = law
        self.nx = (5 if law.observer else 2) * n
        self.sensed, self.comms = sensed, comms
        self.noise_links = links.count if (noise and sensed) else 0
        self.ms = (n + self.noise_links) if sensed else 0
        self.s0 = self.nx
        self.c0 = self.nx + self.ms
        self.nz = self.c0 + (2 * self.mh if comms else 0)
        self.gains = gains
        self.graphs, self.links = graphs, links
        self.sparse = self.nz > DENSE_FLOW  # flows as the action of a sparse exponential
        self._M, self._E, self._local = {}, {}, {}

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
        """Rows of z a broadcast takes: what the law sends (``[p̂, v̂]`` under (57), ``[p, v]`` under (101))."""
        first, second = self.law.sent
        assert second == first + 1  # noqa: S101 — position and velocity blocks are adjacent
        return slice(first * self.n, (second + 1) * self.n)

    @property
    def held_sensed(self) -> slice:
        return slice(self.s0, self.s0 + self.ms)

    @property
    def held_packets(self) -> slice:
        return slice(self.c0, self.c0 + 2 * self.mh)

    def _place(self, cols: slice, m):
        """An (N, nz) matrix holding ``m`` at the columns ``cols`` (NumPy, or CSR when ``sparse``)."""
        if self.sparse:
            import scipy.sparse as sp

            coo = sp.coo_matrix(m)
            return sp.csr_matrix((coo.data, (coo.row, coo.col + cols.start)), shape=(m.shape[0], self.nz))
        out = np.zeros((m.shape[0], self.nz))
        out[:, cols] = as_dense(m)
        return out

    def matrix(self, mode: int):
        """``dz/dt = M_σ z`` (held rows zero, or the timestamped ramp), shape (nz, nz): NumPy, or CSR when ``sparse``.

        The signals of the law (:mod:`uuvsynth.lmi.laws`) as matrices over z: the sensed sum from the
        held sample (``W_σ M h_s``, plus each link's held noise) or, ideal, ``H p``; the relative sums of
        the sent quantities from the held packets (``d̃_i q_i − Σ_j a_ij q_j``) or, ideal, ``H q``.
        """
        if mode in self._M:
            return self._M[mode]
        n, g, W, law = self.n, self.graphs[mode], self.links.W[mode], self.law
        if self.sparse:
            import scipy.sparse as sp

            H = sp.csr_matrix(g.H)
            Dt, eye = sp.diags(H.diagonal()), sp.identity(n, format="csr")  # d̃_i = degree + b_i
        else:
            H = g.dense_H()
            Dt, eye = np.diag(np.diag(H)), np.eye(n)
            W = as_dense(W)
        own = [self._place(self.block(k), eye) for k in range(self.nx // n)]
        if self.sensed:  # Σ_j a_ij m_ij + b_i m_i0 of the held sample, and its noise per link
            y = self._place(slice(self.s0, self.s0 + n), W @ self.links.measured())
            if self.noise_links:
                y = y + self._place(slice(self.s0 + n, self.s0 + self.ms), W)
        else:
            y = self._place(self.block(0), H)
        first, second = law.sent
        if self.comms:  # Σ_j a_ij q_ij over each follower link's own packet, or Σ_j a_ij q_j per sender
            R = W[:, :self.mh] if self.per_link else W @ self.links.senders()
            hp, hv = slice(self.c0, self.c0 + self.mh), slice(self.c0 + self.mh, self.c0 + 2 * self.mh)
            r_p = self._place(self.block(first), Dt) - self._place(hp, R)
            r_v = self._place(self.block(second), Dt) - self._place(hv, R)
        else:
            r_p, r_v = self._place(self.block(first), H), self._place(self.block(second), H)
        u = law.input(law.gain(self.gains), y, r_p, r_v, own[4] if law.compensates else None)
        rows = [own[1], u]  # (49) with d = 0
        if law.observer:
            rows += observer_rates(self.gains.L_s, own[3], own[4], u, innovation(r_p, y))
        held = self.nz - self.nx
        if self.sparse:
            import scipy.sparse as sp

            tail = sp.csr_matrix((held, self.nz))
            if self.extrapolate:  # timestamped packets: the held positions move with the held velocities
                ramp = self._place(slice(self.c0 + self.mh, self.c0 + 2 * self.mh), sp.identity(self.mh))
                tail = sp.vstack([sp.csr_matrix((self.ms, self.nz)), ramp, sp.csr_matrix((self.mh, self.nz))])
            M = sp.vstack(rows + [tail], format="csr")
        else:
            M = np.zeros((self.nz, self.nz))
            M[:self.nx] = np.vstack(rows)
            if self.extrapolate:
                M[self.c0:self.c0 + self.mh] = self._place(slice(self.c0 + self.mh, self.c0 + 2 * self.mh),
                                                           np.eye(self.mh))
        self._M[mode] = M
        return M

    def propagate(self, mode: int, steps: int, dt: float, z: np.ndarray) -> np.ndarray:
        """``expm(M_σ · steps · dt) z``: a cached dense exponential, or (large fleets) the exact
        per-follower flow when the loop is local between events, else the sparse exponential's action."""
        if not self.sparse:
            return self.flow(mode, steps, dt) @ z
        if mode not in self._local:
            self._local[mode] = LocalFlow.of(self.matrix(mode), self.n, self.nx)
        if self._local[mode] is not None:
            return self._local[mode](steps * dt, z)
        from scipy.sparse.linalg import expm_multiply

        return expm_multiply(self.matrix(mode) * (steps * dt), z)


class LocalFlow:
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
    def of(cls, M, n: int, nx: int) -> LocalFlow | None:
        """From the generator ``M`` (CSR); None when it couples followers between events (ideal sensing
        or comms: ``H`` acts on the current state) or the held inputs' own dynamics are not nilpotent of
        order 2."""
        import scipy.sparse as sp

        b = nx // n
        Ax, Ahx = sp.csr_matrix(M[:nx, :nx]), sp.csr_matrix(M[nx:, :nx])
        Ax.eliminate_zeros()
        Ax = Ax.tocoo()
        if np.any(Ax.row % n != Ax.col % n) or Ahx.count_nonzero():  # followers coupled between events
            return None
        A = np.zeros((n, b, b))
        np.add.at(A, (Ax.row % n, Ax.row // n, Ax.col // n), Ax.data)
        Axh, Ah = sp.csr_matrix(M[:nx, nx:]), sp.csr_matrix(M[nx:, nx:])
        Ah.eliminate_zeros()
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


def as_dense(M) -> np.ndarray:
    return M if isinstance(M, np.ndarray) else M.toarray()
