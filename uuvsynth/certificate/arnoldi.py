"""certificate — a large union component's monodromy: modal transitions, and ρ by Arnoldi on vectors.

Within one mode the error matrix is block diagonal over that mode's own components, and on a
component ``H^p = U Λ Uᵀ`` gives the exact modal transition
``(U ⊗ I) blockdiag(expm((A_s − λ_i L_s C_s) τ)) (Uᵀ ⊗ I)`` — small 3 × 3 exponentials and two
products with U. ρ(Φ) is then the dominant eigenvalue of the period's product, found by Arnoldi
(ARPACK ``eigs``) acting on vectors. Mode components above ``MODAL_LIMIT`` followers (dense ``eigh``)
are not attempted. When ARPACK is slow, a verified eigenpair clearly above 1 may end the test early
— as not certified only (:func:`_verified_above_one` states what it proves); a ρ it cannot resolve
is NaN, not certified. Used by :mod:`uuvsynth.certificate.periodic`.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

from ..errors import TopologyError
from ..graph.topology import Graph, blocks
from ..lmi.channel import error_operator, expm

MODAL_LIMIT = 5000  # followers per mode component: eigh of its block for the modal transition
ARNOLDI_TOL = 1e-6  # relative accuracy of ρ by Arnoldi (the test asks ρ < 1 − ARNOLDI_MARGIN)
ARNOLDI_MARGIN = 1e-4  # ... a hundred times the accuracy, so an inaccurate ρ near 1 is not certified
ARNOLDI_BASIS = 60  # Krylov basis: Φ's leading eigenvalues cluster (one per near-λ_min mode)
ARNOLDI_FIRST = 8  # ARPACK restarts (about ARNOLDI_BASIS products each) before the early stop is tried ...
ARNOLDI_RESTARTS = 20  # ... and before ρ is declared unresolved (the dwell-time search stops at the first)


_FACTORS: dict | None = None  # (graph, union component) → modal parts, inside :func:`reuse_factors` only


@contextlib.contextmanager
def reuse_factors():
    """Keep every mode's eigendecomposition computed inside the block for reuse within it (the
    certificate and the hint's dwell-time search factor the same blocks); freed on exit."""
    global _FACTORS
    outer, _FACTORS = _FACTORS, {} if _FACTORS is None else _FACTORS
    try:
        yield
    finally:
        _FACTORS = outer


def _modal_parts(graph: Graph, nodes: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``(local nodes (B, s), λ (B, s), U (B, s, s))`` of the mode's components inside the union
    component ``nodes``, one entry per component size (batched ``eigh``)."""
    if _FACTORS is None:
        return _factor(graph, nodes)
    key = (id(graph), np.asarray(nodes, dtype=np.int64).tobytes())
    if key not in _FACTORS:
        _FACTORS[key] = (graph, _factor(graph, nodes))  # the graph is kept so that its id stays its own
    return _FACTORS[key][1]


def _factor(graph: Graph, nodes: np.ndarray):
    local = np.full(graph.n, -1)
    local[nodes] = np.arange(nodes.size)
    by_size: dict[int, list[np.ndarray]] = {}
    for comp in graph.components:
        if local[comp.nodes[0]] >= 0:
            if comp.size > MODAL_LIMIT:
                raise TopologyError(f"mode {graph.name}: the monodromy test needs the eigenvectors of a component "
                                    f"of {comp.size:,} followers, more than the {MODAL_LIMIT:,} it handles; split "
                                    "the fleet or certify the modes separately")
            by_size.setdefault(comp.size, []).append(comp.nodes)
    out = []
    for group in by_size.values():
        stack = np.stack(group)
        lam, U = np.linalg.eigh(blocks(graph, stack))
        out.append((local[stack], lam, U))
    return out


class _Modal:
    """One mode's transition over one dwell on a union component, acting on node-major vectors."""

    def __init__(self, parts, A: np.ndarray, G: np.ndarray, tau: float):
        self.c = A.shape[0]
        # one c × c exponential per eigenvalue of each component
        self.pieces = [(idx, U, expm(error_operator(lam[..., None, None], A, G) * tau)) for idx, lam, U in parts]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        X = x.reshape(-1, self.c)
        out = np.empty_like(X)
        for idx, U, E in self.pieces:  # components of one size at a time: (B, s, s) @ (B, s, c)
            Y = np.einsum("bsij,bsj->bsi", E, U.transpose(0, 2, 1) @ X[idx])
            out[idx] = U @ Y
        return out.ravel()


@dataclass(frozen=True)
class Radius:
    """ρ of one period's product by Arnoldi, and how it was obtained.

    Attributes
    ----------
    rho : float
        ARPACK's converged ρ; with ``early``, the modulus of a verified Ritz value above 1 (a lower
        bound on the pseudospectral radius, see :func:`_verified_above_one`); NaN when neither.
    early : bool
    residual : float
        ``‖Φx − μx‖ / ‖x‖`` of the verified pair (``early`` only).
    products : int
        Period products applied.
    """

    rho: float
    early: bool = False
    residual: float = float("nan")
    products: int = 0


def _verified_above_one(period, size: int, v0: np.ndarray) -> tuple[float, float] | None:
    """A Ritz pair ``(μ, x)`` of Φ with ``|μ| − r ≥ 1 + ARNOLDI_MARGIN`` and ``r ≤ ARNOLDI_TOL |μ|``,
    ``r = ‖Φx − μx‖ / ‖x‖`` recomputed with Φ itself (not the Krylov estimate), or None.

    What it proves: μ is an exact eigenvalue of ``Φ − r x̂ x̂ᴴ`` (x̂ = x/‖x‖), a perturbation of
    2-norm r, so μ lies in the r-pseudospectrum of Φ. Hence either ρ(Φ) ≥ |μ| > 1, or ρ(Φ) < |μ|
    and then ``(μ − Φ)⁻¹ = Σ Φᵏ/μᵏ⁺¹`` gives ``sup_k ‖Φᵏ‖ ≥ (|μ| − 1)/r`` (at least 1e2 here):
    the error grows for some period count by that factor, which is no certificate of decay. It
    never proves ρ < 1, so it only ever ends a test as not certified. For a normal Φ it also
    gives ``ρ ≥ |μ| − r``. The residual asked for is the one ARPACK accepts as converged.
    """
    m = min(size, 2 * ARNOLDI_BASIS)
    V = np.zeros((m + 1, size))
    Hm = np.zeros((m + 1, m))
    V[0] = v0 / np.linalg.norm(v0)
    for j in range(m):
        w = period(V[j])
        for _ in range(2):  # classical Gram–Schmidt, twice (keeps V orthonormal to working precision)
            h = V[:j + 1] @ w
            w -= h @ V[:j + 1]
            Hm[:j + 1, j] += h
        Hm[j + 1, j] = np.linalg.norm(w)
        if Hm[j + 1, j] <= 1e-14 * np.abs(Hm[:j + 2, :j + 1]).max():
            m = j + 1  # invariant subspace: the Ritz values are eigenvalues
            break
        V[j + 1] = w / Hm[j + 1, j]
    theta, S = np.linalg.eig(Hm[:m, :m])
    estimate = np.abs(Hm[m, m - 1] * S[m - 1])  # ‖Φx − θx‖ of each unit Ritz vector, from the Krylov relation
    ok = (np.abs(theta) - estimate >= 1 + ARNOLDI_MARGIN) & (estimate <= ARNOLDI_TOL * np.abs(theta))
    for k in np.flatnonzero(ok)[np.argsort(-np.abs(theta[ok]))][:3]:  # verify the best few explicitly
        x = S[:, k] @ V[:m]
        r = float(np.linalg.norm(period(x) - theta[k] * x) / np.linalg.norm(x))
        mu = float(abs(theta[k]))
        if mu - r >= 1 + ARNOLDI_MARGIN and r <= ARNOLDI_TOL * mu:
            return mu, r
    return None


def _arnoldi_radius(steps: list[_Modal], size: int, restarts: int | None = None) -> Radius:
    """ρ of the product of the steps (the first acts first), by ARPACK on the operator.

    ARPACK first gets ``ARNOLDI_FIRST`` restarts (enough for a separated dominant eigenvalue).
    If it has not converged (clustered or defective leading eigenvalues), a verified Ritz pair
    clearly above 1 ends the test as not certified (:func:`_verified_above_one`); failing that,
    ARPACK starts again with ``restarts`` (default ``ARNOLDI_RESTARTS``), and if that fails too
    ρ is NaN (not resolved: not certified). Nothing here ever stops early towards a certificate.
    """
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

    count = [0]

    def period(x):
        x = np.asarray(x).ravel()
        if np.iscomplexobj(x):
            return period(x.real) + 1j * period(x.imag)
        count[0] += 1
        for step in steps:
            x = step(x)
        return x

    op = LinearOperator((size, size), matvec=period, dtype=float)
    v0 = np.random.default_rng(0).standard_normal(size)

    def arpack(maxiter: int) -> float | None:
        # k = 1: ARPACK keeps a complex pair together, and asking for more makes it converge the
        # next (often clustered) ones too — 30× the work on a 2000-follower set for the same ρ.
        try:
            return float(np.max(np.abs(eigs(op, k=1, which="LM", tol=ARNOLDI_TOL, ncv=min(size - 1, ARNOLDI_BASIS),
                                            return_eigenvectors=False, v0=v0, maxiter=maxiter))))
        except ArpackNoConvergence:
            return None

    restarts = ARNOLDI_RESTARTS if restarts is None else restarts
    rho = arpack(min(ARNOLDI_FIRST, restarts))
    if rho is not None:
        return Radius(rho, products=count[0])
    found = _verified_above_one(period, size, v0)
    if found is not None:
        return Radius(found[0], early=True, residual=found[1], products=count[0])
    rho = arpack(restarts) if restarts > ARNOLDI_FIRST else None
    return Radius(float("nan") if rho is None else rho, products=count[0])
