"""Stage 5a — switching schedules: one-period transition matrices and what they prove (SPEC A7.4–A7.5).

For a cyclic schedule ``σ_1..σ_M`` with dwells ``τ_1..τ_M`` the estimation and tracking errors
over one period are ``Φ_obs = Π_{k=M..1} expm((I_N ⊗ A_s − H_σk ⊗ L_s C_s) τ_k)`` and likewise
``Φ_ctl``; the full error system is block triangular, so ``ρ(Φ_obs) < 1`` and ``ρ(Φ_ctl) < 1``
decide its stability exactly — joint connectivity alone does not. A random-order schedule gets a
sufficient test instead: every product of ``m`` transitions contracts in the 2-norm (a bound on
the joint spectral radius). The dwell-time map is ρ over a grid of common dwell times.

Scale. Nodes in different components of the union over the sequence never interact, so Φ is block
diagonal over those union components and ρ is the largest over them. A union component of up to
``DENSE_MONODROMY`` followers gets dense ``expm`` (batched over components of equal size). A larger
one is never formed: within one mode the error matrix is block diagonal over that mode's own
components, and on a component ``H^p = U Λ Uᵀ`` gives the exact modal transition
``(U ⊗ I) blockdiag(expm((A_s − λ_i L_s C_s) τ)) (Uᵀ ⊗ I)`` — small 3 × 3 exponentials and two
products with U. ρ(Φ) is then the dominant eigenvalue of the period's product, found by Arnoldi
(ARPACK ``eigs``) acting on vectors. Mode components above ``MODAL_LIMIT`` followers (dense ``eigh``)
are not attempted: the monodromy is then reported as not computed, with the reason.

NumPy only up to ``DENSE_MONODROMY`` followers (:func:`uuvsynth.channel.expm`), so deployed gains of
small fleets are re-certified without SciPy.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .channel import A_0s, A_s, B_0s, C_s, expm
from .config import Schedule
from .errors import TopologyError
from .topology import Graph, blocks, union_graph

JSR_PRODUCTS = 4096  # most products the all-orders bound of a random schedule may enumerate
DENSE_MONODROMY = 200  # followers per union component: dense 3n × 3n transitions up to this many
MODAL_LIMIT = 5000  # followers per mode component: eigh of its block for the modal transition
ARNOLDI_TOL = 1e-6  # relative accuracy of ρ by Arnoldi (the test asks ρ < 1 − ARNOLDI_MARGIN)
ARNOLDI_MARGIN = 1e-4  # ... a hundred times the accuracy, so an inaccurate ρ near 1 is not certified
ARNOLDI_BASIS = 60  # Krylov basis: Φ's leading eigenvalues cluster (one per near-λ_min mode)


@dataclass(frozen=True)
class Monodromy:
    """One-period monodromy of the observer and tracking error systems (A7.4).

    Attributes
    ----------
    rho_obs, rho_ctl : float
        Spectral radii of Φ_obs (3N × 3N) and Φ_ctl (2N × 2N).
    period : float
        Σ τ_k (s).
    method : str
        ``"dense"`` (every union component small) or ``"modal Arnoldi"``.
    rate_obs, rate_ctl : float
        ``ln ρ / period`` (1/s): negative when the error decays.
    """

    rho_obs: float
    rho_ctl: float
    period: float
    method: str = "dense"

    @property
    def limit(self) -> float:
        """What ρ must stay below: 1, less a margin for Arnoldi's inexact ρ."""
        return 1.0 if self.method == "dense" else 1.0 - ARNOLDI_MARGIN

    @property
    def rate_obs(self) -> float:
        return float(np.log(self.rho_obs) / self.period)

    @property
    def rate_ctl(self) -> float:
        return float(np.log(self.rho_ctl) / self.period)


@dataclass(frozen=True)
class DwellMap:
    """ρ(Φ_obs), ρ(Φ_ctl) of the cyclic sequence for a common dwell time τ per entry (A7.5).

    Attributes
    ----------
    dwell : ndarray, shape (G,)
        Common dwell times (s).
    rho_obs, rho_ctl : ndarray, shape (G,)
    stable : tuple of (float, float)
        Closed ranges of the grid where both radii are below 1.
    """

    dwell: np.ndarray
    rho_obs: np.ndarray
    rho_ctl: np.ndarray
    stable: tuple[tuple[float, float], ...]


def observer_error_matrix(H: np.ndarray, L_s: np.ndarray) -> np.ndarray:
    """``I_N ⊗ A_s − H ⊗ L_s C_s`` of (59) for one channel, shape (3N, 3N), node-major; H dense."""
    n = H.shape[0]
    return np.kron(np.eye(n), A_s) - np.kron(H, np.outer(L_s, C_s[0]))


def controller_error_matrix(H: np.ndarray, K_s: np.ndarray) -> np.ndarray:
    """``I_N ⊗ A_0s + H ⊗ B_0s K_s`` of (61) for one channel, shape (2N, 2N), node-major; H dense."""
    n = H.shape[0]
    return np.kron(np.eye(n), A_0s) + np.kron(H, np.outer(B_0s[:, 0], K_s))


def _radius(M: np.ndarray) -> np.ndarray:
    """Spectral radius over the last two axes."""
    return np.max(np.abs(np.linalg.eigvals(M)), axis=-1)


def error_stack(H: np.ndarray, A: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``I ⊗ A + H ⊗ G`` for a stack of structure blocks, node-major.

    Parameters
    ----------
    H : ndarray, shape (B, s, s)
    A, G : ndarray, shape (c, c)

    Returns
    -------
    ndarray, shape (B, c s, c s)
    """
    B, s = H.shape[:2]
    c = A.shape[0]
    M = np.einsum("bij,kl->bikjl", H, G)
    M[:, np.arange(s), :, np.arange(s), :] += A  # the diagonal node blocks
    return M.reshape(B, c * s, c * s)


def _observer_parts(L_s):
    return A_s, -np.outer(L_s, C_s[0])


def _controller_parts(K_s):
    return A_0s, np.outer(B_0s[:, 0], K_s)


def _transitions(graphs: tuple[Graph, ...], sequence, L_s, K_s, dwell: np.ndarray, nodes: np.ndarray | None = None):
    """expm of each sequence entry's error matrices, for each dwell in ``dwell`` (shape (G, k)).

    With ``nodes`` (B, s), the blocks on those node sets (union components), shape (B, G, ·, ·);
    without, the whole fleet, shape (G, ·, ·).
    """
    obs, ctl = [], []
    for k, mode in enumerate(sequence):
        H = graphs[mode].dense_H()[None] if nodes is None else blocks(graphs[mode], nodes)
        tau = dwell[:, k][None, :, None, None]
        for out, (A, G) in ((obs, _observer_parts(L_s)), (ctl, _controller_parts(K_s))):
            E = expm(error_stack(H, A, G)[:, None] * tau)
            out.append(E[0] if nodes is None else E)
    return obs, ctl


def _period_product(factors: list[np.ndarray]) -> np.ndarray:
    """Π_{k=M..1} factors[k] (the first entry acts first), batched over the leading axes."""
    out = factors[0]
    for F in factors[1:]:
        out = F @ out
    return out


def _modal_parts(graph: Graph, nodes: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``(local nodes, λ, U)`` of each of the mode's components inside the union component ``nodes``."""
    local = np.full(graph.n, -1)
    local[nodes] = np.arange(nodes.size)
    out = []
    for comp in graph.components:
        if local[comp.nodes[0]] >= 0:
            if comp.size > MODAL_LIMIT:
                raise TopologyError(f"mode {graph.name}: the monodromy test needs the eigenvectors of a component "
                                    f"of {comp.size:,} followers, more than the {MODAL_LIMIT:,} it handles; split "
                                    "the fleet or certify the modes separately")
            lam, U = np.linalg.eigh(blocks(graph, comp.nodes[None])[0])
            out.append((local[comp.nodes], lam, U))
    return out


class _Modal:
    """One mode's transition over one dwell on a union component, acting on node-major vectors."""

    def __init__(self, parts, A: np.ndarray, G: np.ndarray, tau: float):
        self.c = A.shape[0]
        # one c × c exponential per eigenvalue of each component
        self.pieces = [(idx, U, expm((A[None] + lam[:, None, None] * G[None]) * tau)) for idx, lam, U in parts]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        X = x.reshape(-1, self.c)
        out = np.empty_like(X)
        for idx, U, E in self.pieces:
            out[idx] = U @ np.einsum("mij,mj->mi", E, U.T @ X[idx])
        return out.ravel()


def _arnoldi_radius(steps: list[_Modal], size: int) -> float:
    """ρ of the product of the steps (the first acts first), by ARPACK on the operator."""
    from scipy.sparse.linalg import LinearOperator, eigs

    def period(x):
        x = np.asarray(x, dtype=complex if np.iscomplexobj(x) else float).ravel()
        if np.iscomplexobj(x):
            return period(x.real) + 1j * period(x.imag)
        for step in steps:
            x = step(x)
        return x

    op = LinearOperator((size, size), matvec=period, dtype=float)
    # k = 1: ARPACK keeps a complex pair together, and asking for more makes it converge the next
    # (often clustered) ones too — 30× the work on a 2000-follower set for the same ρ.
    vals = eigs(op, k=1, which="LM", tol=ARNOLDI_TOL, ncv=min(size - 1, ARNOLDI_BASIS), return_eigenvectors=False,
                v0=np.random.default_rng(0).standard_normal(size))
    return float(np.max(np.abs(vals)))


def _union_components(graphs: tuple[Graph, ...], sequence) -> list[np.ndarray]:
    """Node sets of the components of the union over the sequence's modes (they never interact)."""
    union = union_graph([graphs[k] for k in sorted(set(sequence))])
    return [c.nodes for c in union.components]


def schedule_monodromy(graphs: tuple[Graph, ...], schedule: Schedule, L_s: np.ndarray, K_s: np.ndarray) -> Monodromy:
    """Exact one-period test of a cyclic schedule over the given mode graphs (A7.4).

    Raises
    ------
    TopologyError
        A mode component of a large union component exceeds ``MODAL_LIMIT`` followers.
    """
    dwell = np.asarray(schedule.dwell)[None, :]
    comps = _union_components(graphs, schedule.sequence)
    rho = {"obs": 0.0, "ctl": 0.0}
    by_size: dict[int, list[np.ndarray]] = {}
    for c in comps:
        by_size.setdefault(c.size, []).append(c)
    method = "dense"
    for size, group in by_size.items():
        if size <= DENSE_MONODROMY:
            obs, ctl = _transitions(graphs, schedule.sequence, L_s, K_s, dwell, np.stack(group))
            rho["obs"] = max(rho["obs"], float(_radius(_period_product(obs)).max()))
            rho["ctl"] = max(rho["ctl"], float(_radius(_period_product(ctl)).max()))
            continue
        method = "modal Arnoldi"
        for nodes in group:
            parts = {m: _modal_parts(graphs[m], nodes) for m in set(schedule.sequence)}
            for key, (A, G) in (("obs", _observer_parts(L_s)), ("ctl", _controller_parts(K_s))):
                steps = [_Modal(parts[m], A, G, tau) for m, tau in zip(schedule.sequence, schedule.dwell)]
                rho[key] = max(rho[key], _arnoldi_radius(steps, A.shape[0] * nodes.size))
    return Monodromy(rho_obs=rho["obs"], rho_ctl=rho["ctl"], period=schedule.period, method=method)


def monodromy(analysis, L_s: np.ndarray, K_s: np.ndarray) -> Monodromy:
    """Exact one-period test of the analysed topology's cyclic schedule (A7.4).

    ``Φ_obs = Π_{k=M..1} expm((I_N ⊗ A_s − H_σk ⊗ L_s C_s) τ_k)``, likewise ``Φ_ctl``.
    """
    return schedule_monodromy(analysis.graphs, analysis.topology.schedule, L_s, K_s)


def _largest_union(graphs: tuple[Graph, ...], sequence) -> int:
    """Followers in the largest component of the union over the sequence's modes."""
    return max(c.size for c in _union_components(graphs, sequence))


def dense_fits(graphs: tuple[Graph, ...], sequence) -> bool:
    """Whether every component of the union over the sequence's modes is small enough for dense
    transitions (``DENSE_MONODROMY`` followers)."""
    return _largest_union(graphs, sequence) <= DENSE_MONODROMY


def _require_dense(graphs: tuple[Graph, ...], sequence, what: str) -> None:
    big = _largest_union(graphs, sequence)
    if big > DENSE_MONODROMY:
        raise TopologyError(f"{what} multiplies dense transition matrices and handles union components of up to "
                            f"{DENSE_MONODROMY} followers; this one has {big:,}")


def all_orders_bound(graphs: tuple[Graph, ...], schedule: Schedule, L_s: np.ndarray,
                     K_s: np.ndarray) -> tuple[float, float, int]:
    """Upper bound on the joint spectral radius of the schedule's transition matrices (random order).

    For the longest product length ``m`` with ``M^m ≤ JSR_PRODUCTS``, returns
    ``max ‖Π‖₂^(1/m)`` over all products of ``m`` entries, for the observer and the tracking error,
    and ``m``. A value below 1 proves convergence for every order of the entries; above 1 proves
    nothing.
    """
    _require_dense(graphs, schedule.sequence, "the all-orders bound")
    obs, ctl = _transitions(graphs, schedule.sequence, L_s, K_s, np.asarray(schedule.dwell)[None, :])
    entries = len(schedule.sequence)
    m = max(1, int(np.floor(np.log(JSR_PRODUCTS) / np.log(max(entries, 2)))))
    bounds = []
    for mats in (np.stack([o[0] for o in obs]), np.stack([c[0] for c in ctl])):
        prods = mats
        for _ in range(m - 1):  # all products of length m, built by one more factor at a time
            prods = (mats[:, None] @ prods[None]).reshape(-1, *mats.shape[1:])
        bounds.append(float(np.max(np.linalg.norm(prods, ord=2, axis=(1, 2))) ** (1.0 / m)))
    return bounds[0], bounds[1], m


def dwell_map(analysis, L_s: np.ndarray, K_s: np.ndarray, dwell: np.ndarray) -> DwellMap:
    """ρ(Φ_obs) and ρ(Φ_ctl) of the cyclic sequence with one common dwell time per entry.

    Parameters
    ----------
    analysis : Analysis
        Of a switching topology.
    dwell : ndarray, shape (G,)
        Common dwell times to evaluate (s).
    """
    sched = analysis.topology.schedule
    dwell = np.asarray(dwell, dtype=float)
    grid = np.repeat(dwell[:, None], len(sched.sequence), axis=1)
    _require_dense(analysis.graphs, sched.sequence, "the dwell-time map")
    obs, ctl = _transitions(analysis.graphs, sched.sequence, L_s, K_s, grid)
    rho_obs, rho_ctl = _radius(_period_product(obs)), _radius(_period_product(ctl))
    return DwellMap(dwell, rho_obs, rho_ctl, stable_ranges(dwell, (rho_obs < 1) & (rho_ctl < 1)))


def stable_ranges(grid: np.ndarray, ok: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Closed ranges of ``grid`` over which ``ok`` holds."""
    out = []
    for good, run in itertools.groupby(range(grid.size), key=lambda i: ok[i]):
        idx = list(run)
        if good:
            out.append((float(grid[idx[0]]), float(grid[idx[-1]])))
    return tuple(out)
