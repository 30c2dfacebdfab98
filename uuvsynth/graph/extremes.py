"""graph — the extremes of a large component's spectrum: an estimate by Lanczos, then a proof.

The estimate: shift-invert Lanczos on one sparse factorisation for chains, rings, strips and 2-D
networks; plain Lanczos for the others (3-D networks, random graphs). The reported ``λ_min`` is a
**verified** lower bound within the relative gap ``VERIFY_GAP`` (unpinned ``LAPLACIAN_GAP``) of the
true value: pinned, ``H^p − σI`` is shown to be a nonsingular M-matrix (a positive ``x`` with
``H^p x > σ x``); unpinned, the inertia of ``L^p − σI``. A bound that cannot be verified raises
:class:`SpectrumError` (exit 3), never a verdict about the topology. Used by
:mod:`uuvsynth.graph.spectra` for components above its ``SPECTRUM_LIMIT``.
"""

from __future__ import annotations

import numpy as np

from ..errors import SpectrumError
from .kernel import gershgorin

LANCZOS_TOL = 1e-10  # relative accuracy asked of ARPACK (shift-invert, factorised graphs)
LANCZOS_ACCURACY = 3e-8  # plain Lanczos (wide graphs): relative error of the λ_min estimate, < VERIFY_SHIFT
LANCZOS_STEPS = 20000  # plain Lanczos steps before the estimate goes to the certificate as it is
LANCZOS_RESTARTS = 30  # ARPACK restarts for λ_max before falling back to Gershgorin's bound
ENVELOPE_LIMIT = 2e7  # RCM envelope entries (x 8 B) up to which a component is factorised ...
ENVELOPE_FLOPS = 5e9  # ... and its factorisation work (Σ row width²)
FACTOR_FLOPS = 2e9  # or when the widest RCM row cubed is below this (2-D networks)
SHIFT = 1e-8  # relative shift that makes an unpinned L^p invertible
VERIFY_GAP = 1e-6  # stated relative gap of a sparse pinned λ_min: verified bound ≥ (1 − VERIFY_GAP) · true value
LAPLACIAN_GAP = 1e-4  # ... of an unpinned λ_2, whose LDLᵀ may grow (allowance below)
VERIFY_SHIFT = 1e-7  # σ = μ (1 − VERIFY_SHIFT): the shift proved to lie below λ_min (μ a Rayleigh quotient)
VERIFY_ROUNDS = 3  # shifts tried, each from the last certificate's Rayleigh quotient
CG_RESIDUAL = 0.5  # conjugate gradients' residual, relative to ‖b‖∞: H x > σ x needs it below 1
CG_STEPS = 20000  # conjugate-gradient steps before the certificate is checked anyway
EPS = float(np.finfo(float).eps)


def _ordering(H):
    """Reverse Cuthill–McKee order of ``H`` and whether to factorise it: when its envelope (the fill
    of a factorisation in that order, known before factorising) is small — chains, rings, thin
    strips — or its widest row cubed (about the cost of the dense separators minimum degree leaves:
    2-D networks, small 3-D ones) is below ``FACTOR_FLOPS``."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    p = reverse_cuthill_mckee(H, symmetric_mode=True)
    Hp = H[p][:, p]
    width = np.maximum(np.arange(Hp.shape[0]) - np.minimum.reduceat(Hp.indices, Hp.indptr[:-1]), 0).astype(float)
    thin = width.sum() <= ENVELOPE_LIMIT and (width**2).sum() <= ENVELOPE_FLOPS
    return p, bool(thin or width.max() ** 3 <= FACTOR_FLOPS)


def _factor(A):
    """Sparse LU of a symmetric ``A`` with SuperLU's minimum-degree order on ``A + Aᵀ`` applied to
    rows and columns alike and no pivoting (``diag_pivot_thresh=0`` takes every diagonal pivot that
    is not exactly zero). Only components :func:`_ordering` finds cheap get here, and unpinned
    ones for their inertia (a 3-D network of 10⁵: about 10 s and 1 GB)."""
    from scipy.sparse.linalg import splu

    return splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def highest(H) -> float:
    """``λ_max`` by Lanczos, or Gershgorin's bound when Lanczos is slow (clustered
    tops of long chains); used for reporting only — certificates use the bound itself."""
    from scipy.sparse.linalg import ArpackNoConvergence, eigsh

    try:
        return float(eigsh(H, k=1, which="LA", tol=1e-8, maxiter=LANCZOS_RESTARTS, return_eigenvectors=False)[0])
    except ArpackNoConvergence:
        return gershgorin(H)


def _rayleigh(H, x) -> float:
    """``xᵀHx / xᵀx``: an upper bound on λ_min (on λ_2 when ``x ⊥ 1``), by the min–max theorem."""
    return float(x @ (H @ x) / (x @ x))


def _collatz_wielandt(H, x) -> float:
    """``min_i (H x)_i / x_i`` less its rounding: a lower bound on λ_min of an irreducible
    nonsingular M-matrix for any ``x > 0`` (``-inf`` otherwise). The product's rounding is at most
    ``γ_k (|H| |x|)_i`` with ``k`` the row's entries (Higham, Accuracy and Stability, §3.1)."""
    if not np.all(x > 0):
        return -np.inf
    gamma = 2 * (np.diff(H.indptr) + 2) * EPS  # twice γ_{k+2}: also covers the rounding of |H||x|
    low = float(np.min((H @ x - gamma * (abs(H) @ x)) / x))
    return low - 4 * EPS * abs(low)  # the division's and subtraction's rounding


def _conjugate_gradients(A, b, precondition):
    """Preconditioned conjugate gradients on ``A x = b`` until ``max_i |r_i| ≤ CG_RESIDUAL
    max_i |b_i|`` (the componentwise test the certificate needs, looser than a 2-norm one)."""
    x, r = np.zeros_like(b), b.copy()
    z = precondition(r)
    p, rz = z.copy(), float(r @ z)
    limit = CG_RESIDUAL * float(np.max(np.abs(b)))
    for _ in range(CG_STEPS):
        if np.max(np.abs(r)) <= limit:
            break
        Ap = A @ p
        curvature = float(p @ Ap)
        if not curvature > 0:  # A is not positive definite (σ above λ_min): the certificate fails
            break
        step = rz / curvature
        x += step * p
        r -= step * Ap
        z = precondition(r)
        rz, previous = float(r @ z), rz
        p = z + (rz / previous) * p
    return x


def _shifted_solver(H, lu):
    """``(σ, b) ↦ x ≈ (H − σI)⁻¹ b`` by conjugate gradients, preconditioned by the factorisation
    ``lu`` of ``H`` when there is one (``I − σH⁻¹`` has one small eigenvalue, ≈ 1 − σ/λ_min, and the
    rest above 1 − λ_min/λ_2: a few steps), else by the diagonal. Accuracy only decides whether the
    certificate closes: its bound checks ``x`` itself."""
    d = H.diagonal()

    def solve(sigma: float, b):
        precondition = lu.solve if lu is not None else (lambda r: r / np.maximum(d - sigma, EPS))
        return _conjugate_gradients((H - sigma * _identity(H.shape[0])).tocsr(), b, precondition)

    return solve


def _pinned_bound(H, mu: float, solve, where: str) -> float:
    """Verified λ_min of a pinned component: the Collatz–Wielandt bound of ``x = (H − σI)⁻¹ 1``.

    For ``σ < λ_min``, ``H − σI`` is a nonsingular M-matrix, its inverse is entrywise positive and
    ``(H x)_i / x_i = σ + 1/x_i > σ``: the bound is at least σ. Positivity of ``x`` and the bound
    are checked on the computed ``x``, so an inexact solve (or σ above λ_min) can only make the
    certificate fail, never wrong. The gap is measured to the Rayleigh quotient of ``x`` (an upper
    bound; ``x`` is dominated by the eigenvector nearest σ), from which a failed shift is retried.
    """
    low = -np.inf
    for _ in range(VERIFY_ROUNDS):
        x = solve(mu * (1 - VERIFY_SHIFT), np.ones(H.shape[0]))
        low = max(low, _collatz_wielandt(H, x))
        if np.all(np.isfinite(x)) and np.any(x):
            mu = _rayleigh(H, x)  # ≥ λ_min; the estimate's own error no longer counts
            if mu - low <= VERIFY_GAP * mu:
                return low
    raise SpectrumError(f"{where}: λ_min not verified: the bracket [{low:.6g}, {mu:.6g}] is wider than the "
                        f"relative gap {VERIFY_GAP:g} (Collatz–Wielandt certificate of (H − σI)⁻¹1)")


def _laplacian_bound(H, mu: float, where: str) -> float:
    """Verified λ_2 of an unpinned component's ``L^p``: the inertia of ``L^p − σI``.

    An LDLᵀ without pivoting (symmetric order, diagonal pivots) has the inertia of the matrix it
    factorises (Sylvester); exactly one negative pivot (the structural zero) proves ``λ_2 > σ``.
    The computed factors are exact for ``L^p − σI + E`` with ``|E| ≤ γ_k |L̂||Û|`` (Higham, Thm 9.3),
    so ``σ − ‖E‖₂`` is the bound, with ``‖E‖₂ ≤ max(‖E‖₁, ‖E‖∞)``. An indefinite LDLᵀ can grow
    (a ring's two ends meet in a small pivot), hence the wider ``LAPLACIAN_GAP``.
    """
    sigma = mu * (1 - VERIFY_SHIFT)
    try:
        lu = _factor((H - sigma * _identity(H.shape[0])).tocsr())
    except (RuntimeError, MemoryError) as exc:
        raise SpectrumError(f"{where}: λ_2 not verified: LDLᵀ of L − σI failed ({exc})") from None
    d = lu.U.diagonal()
    negative = int(np.sum(d < 0))
    if not np.array_equal(lu.perm_r, lu.perm_c) or negative != 1 or not np.all(d):
        raise SpectrumError(f"{where}: λ_2 not verified: L − σI at σ = {sigma:.6g} has {negative} negative pivots "
                            "(1 expected) or was pivoted")
    L, U = abs(lu.L), abs(lu.U)
    k = int(np.diff(L.tocsr().indptr).max())  # terms of the longest inner product Σ_k L_ik U_kj
    one = np.ones(H.shape[0])
    allowance = (k + 2) * EPS / (1 - (k + 2) * EPS) * max(float((L @ (U @ one)).max()), float((one @ L @ U).max()))
    low = sigma - 2 * allowance  # twice: the products |L̂||Û|1 are rounded too
    if mu - low > LAPLACIAN_GAP * mu:
        raise SpectrumError(f"{where}: λ_2 not verified: rounding allowance {allowance:.3g} of the LDLᵀ exceeds the "
                            f"relative gap {LAPLACIAN_GAP:g} of λ_2 ≈ {mu:.6g}")
    return low


def _lanczos(H, v, deflate) -> tuple[float, float]:
    """Lowest and highest Ritz values of plain Lanczos on ``H`` from ``v``, stopped when the lowest
    is within ``LANCZOS_ACCURACY`` (relative) of an eigenvalue by its residual ``r``: ``min(r,
    r²/gap)`` (Kato–Temple, gap to the next Ritz value). Without reorthogonalisation the extreme
    Ritz values stay accurate (Paige); copies that loss of orthogonality creates only shrink the
    gap, which makes the test stricter. Cheap steps: a product and a few vector operations."""
    from scipy.linalg import eigh_tridiagonal

    alpha, beta = [], []
    previous, q, b = np.zeros_like(v), v / np.linalg.norm(v), 0.0
    for step in range(1, LANCZOS_STEPS + 1):
        w = H @ q - b * previous
        alpha.append(float(q @ w))
        w = deflate(w - alpha[-1] * q)  # after the recurrence, which would regrow the zero's eigenvector
        b = float(np.linalg.norm(w))
        beta.append(b)
        if step % 25 == 0 or step == LANCZOS_STEPS or b == 0.0:
            low = eigh_tridiagonal(np.array(alpha), np.array(beta[:-1]), select="i",
                                   select_range=(0, min(1, step - 1)))
            theta, residual = low[0], b * abs(low[1][-1, 0])
            gap = theta[1] - theta[0] if step > 1 else 0.0
            error = min(residual, residual**2 / gap) if gap > 0 else residual
            if error <= LANCZOS_ACCURACY * theta[0] or b == 0.0:
                break
        previous, q = q, w / b
    top = eigh_tridiagonal(np.array(alpha), np.array(beta[:-1]), eigvals_only=True, select="i",
                           select_range=(step - 1, step - 1))
    return float(theta[0]), float(top[0])


def _ritz_lowest(H, pinned: bool, lu) -> tuple[float, float | None]:
    """Estimate of λ_min (λ_2 if unpinned), and of λ_max when it comes for free: shift-invert
    Lanczos on the factorisation ``lu`` of ``H`` (unpinned: ``H + shift I``) when there is one (a
    ring's low spectrum is too clustered for plain Lanczos), else plain Lanczos from ``1`` (pinned:
    close to the positive Perron vector); an unpinned component's structural zero (eigenvector 1)
    is projected out exactly."""
    from scipy.sparse.linalg import LinearOperator, eigsh

    n = H.shape[0]

    def deflate(x):
        x = np.ravel(x)
        return x if pinned else x - x.mean()

    if lu is None:
        start = np.ones(n) if pinned else deflate(np.random.default_rng(0).standard_normal(n))
        return _lanczos(H, start, deflate)
    # the largest of P (H + shift I)^{-1} P is 1/(λ_min + shift)
    op = LinearOperator((n, n), matvec=lambda x: deflate(lu.solve(deflate(x))), dtype=float)
    v = deflate(eigsh(op, k=1, which="LA", tol=LANCZOS_TOL)[1][:, 0])
    return _rayleigh(H, v), None


def extreme_eigenvalues(H, pinned: bool, where: str = "component") -> tuple[float, float]:
    """Smallest positive and largest eigenvalue of one component's sparse block.

    Parameters
    ----------
    H : scipy.sparse matrix, shape (n, n)
        ``H^p`` of a connected component with n ≥ 2 (symmetric, diagonally dominant).
    pinned : bool
        Whether a node is pinned; if not, the structural zero (eigenvector 1) is projected out.
    where : str
        Names the component in errors.

    Returns
    -------
    lambda_min, lambda_max : float
        ``lambda_min`` is a verified lower bound within the relative gap ``VERIFY_GAP`` (unpinned:
        ``LAPLACIAN_GAP``) of a Rayleigh quotient (itself an upper bound), so of the true value.
        ``lambda_max`` is Lanczos' (or Gershgorin's bound).

    Raises
    ------
    SpectrumError
        When the bound cannot be verified to that gap (a numerical failure, not a property of
        the graph).

    Notes
    -----
    Estimate, then proof. The estimate μ is a Lanczos Ritz value (see :func:`_ritz_lowest`). The
    proof, pinned: ``x = (H − σI)⁻¹ 1`` with ``σ = μ (1 − VERIFY_SHIFT)`` is positive with
    ``H x > σ x``, so ``H − σI`` is a nonsingular M-matrix (:func:`_pinned_bound`); unpinned: the
    inertia of ``L^p − σI`` (:func:`_laplacian_bound`). Chains, rings, strips and 2-D networks are
    factorised once (:func:`_ordering`); the others (3-D networks, random graphs) use plain
    Lanczos and Jacobi-preconditioned conjugate gradients (unpinned: and the LDLᵀ).
    """
    from scipy.sparse.linalg import ArpackError

    p, factorise = _ordering(H.tocsr())
    H = H.tocsr()[p][:, p]  # RCM order: also keeps the products' memory access local
    try:
        shift = 0.0 if pinned else SHIFT * float(np.max(2 * H.diagonal()))  # H^p + shift·I is nonsingular
        lu = _factor(H + shift * _identity(H.shape[0])) if factorise else None
        mu, top = _ritz_lowest(H, pinned, lu)
        top = highest(H) if top is None else top
        if pinned:
            return _pinned_bound(H, mu, _shifted_solver(H, lu), where), top
        return _laplacian_bound(H, mu, where), top
    except (ArpackError, MemoryError) as exc:  # ArpackNoConvergence is an ArpackError
        raise SpectrumError(f"{where}: λ_min not verified: {type(exc).__name__} ({exc})") from None


def _identity(n: int):
    from scipy.sparse import identity

    return identity(n, format="csr")
