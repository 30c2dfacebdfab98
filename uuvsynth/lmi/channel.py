"""lmi — one output channel of the extended follower model (49)–(54) and its closed loops.

Every matrix of the method is ``(·) ⊗ I_5`` (SPEC A4), so a design is two channel gains: the DESO's
``L_s`` (3,) and the law's ``K_s`` (2,). For an eigenvalue λ of a structure matrix the decoupled
closed loops (64)–(66) are ``A_s − λ L_s C_s`` and ``A_0s + λ B_0s K_s``, whose characteristic
polynomials are::

    observer:    s³ + λ l1 s² + λ l2 s + λ l3
    controller:  s² − λ k2 s − λ k1

so the achieved decay ``−max Re s`` at any number of eigenvalues is a few array operations on
their roots (closed form, then polished) — no eigen-solver per block. This module imports NumPy
only: certifying deployed gains from the command line costs little more than importing NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.yamlio import N_DOF

# Per-channel extended follower model (49)–(54): x_s = [p; v; d] of one output channel.
A_s = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
C_s = np.array([[1.0, 0.0, 0.0]])
# Tracking states x̄_s = [p; v] and the leader (51)–(52).
A_0s = np.array([[0.0, 1.0], [0.0, 0.0]])
B_0s = np.array([[0.0], [1.0]])


@dataclass(frozen=True)
class Gains:
    """The numbers a fleet runs with: channel gains of the DESO (55), the law (57) and the law (101).

    Attributes
    ----------
    L_s : ndarray, shape (3,)
    K_s : ndarray, shape (2,)
    baseline_K_s : ndarray, shape (2,)
    """

    L_s: np.ndarray
    K_s: np.ndarray
    baseline_K_s: np.ndarray


def lift(M: np.ndarray, channels: int = N_DOF) -> np.ndarray:
    """Channel matrix to the full vehicle: ``M ⊗ I_5`` (state order [p(5); v(5); d(5)])."""
    return np.kron(M, np.eye(channels))


def observer_parts(L_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A_s, −L_s C_s)``: the observer error (59) as ``I ⊗ A + H ⊗ G`` (:func:`error_operator`)."""
    return A_s, -np.outer(L_s, C_s[0])


def controller_parts(K_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A_0s, B_0s K_s)``: the tracking error (61) as ``I ⊗ A + H ⊗ G`` (:func:`error_operator`)."""
    return A_0s, np.outer(B_0s[:, 0], K_s)


def error_operator(H, A: np.ndarray, G: np.ndarray):
    """``I_N ⊗ A + H ⊗ G`` of one channel, node-major: the fleet's closed-loop error matrix.

    With :func:`observer_parts` it is (59), with :func:`controller_parts` (61), with ``H_σ`` a mode
    of (75)–(76); ``H`` a column of eigenvalues (shape (..., 1, 1)) gives the decoupled blocks
    ``A + λ G`` of (65)–(66). ``A`` and ``G`` may be rectangular (the cascade term of (61)).

    Parameters
    ----------
    H : ndarray, shape (..., N, N), or scipy.sparse matrix, shape (N, N)
        Structure matrices (a stack of them when dense).
    A, G : ndarray, shape (r, c)

    Returns
    -------
    ndarray, shape (..., r N, c N), or scipy.sparse CSR matrix, shape (r N, c N) for a sparse ``H``
    """
    if hasattr(H, "tocsr"):  # only a caller holding a sparse H has imported SciPy already
        import scipy.sparse as sp

        return (sp.kron(sp.identity(H.shape[0]), A) + sp.kron(H, G)).tocsr()
    H = np.asarray(H)
    *lead, n, _ = H.shape
    (r, c), nodes = A.shape, np.arange(n)
    M = np.einsum("...ij,kl->...ikjl", H, G)
    M[..., nodes, :, nodes, :] += A  # the diagonal node blocks
    return M.reshape(*lead, r * n, c * n)


# --------------------------------------------------------------------------------------------------
# Decay rates from the characteristic polynomials
# --------------------------------------------------------------------------------------------------


def _cubic_max_real(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``max Re s`` over the roots of ``s³ + a s² + b s + c`` (real coefficients, any shape)."""
    a, b, c = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a, b, c)))
    p = b - a * a / 3  # depressed cubic t³ + p t + q with s = t − a/3
    q = 2 * a**3 / 27 - a * b / 3 + c
    disc = (q / 2) ** 2 + (p / 3) ** 3
    three = disc < 0  # three real roots (then p < 0)
    sq = np.sqrt(np.where(three, 0.0, disc))
    t1 = np.cbrt(-q / 2 + sq) + np.cbrt(-q / 2 - sq)  # Cardano: the one real root
    m = 2 * np.sqrt(np.where(three, -p / 3, 0.0))
    arg = np.clip(3 * q / np.where(three, p * m, 1.0), -1.0, 1.0)
    t3 = m * np.cos(np.arccos(arg) / 3)  # trigonometric form: the largest of the three
    r = np.where(three, t3, t1) - a / 3
    f = ((r + a) * r + b) * r + c
    for _ in range(3):  # Newton on the original cubic polishes the real root, where it helps:
        df = (3 * r + 2 * a) * r + b  # near a double root f′ ≈ 0 and a full step would throw it away
        trial = r - np.where(df != 0, f / np.where(df != 0, df, 1.0), 0.0)
        f_trial = ((trial + a) * trial + b) * trial + c
        better = np.abs(f_trial) < np.abs(f)
        r, f = np.where(better, trial, r), np.where(better, f_trial, f)
    # The other two roots solve s² + β s + γ = 0 with a = β − r, b = γ − rβ, c = −rγ (division by s − r):
    # β = a + r, γ = b + rβ, unless r dominates them (|r|³ > 8|c|, so |r| > 2√|γ|, and a + r cancels:
    # |β| < |r|/2): then a + r loses |a|/|β| of β's digits (1e-10 relative for a pair at −1e-3 beside
    # a root at −1e4), and Vieta's γ = −c/r, β = (γ − b)/r keep them. The cancellation test keeps a root
    # r ≈ 0 of a cubic with c = 0 from counting as dominant (β = −b/r would blow up).
    beta, gamma = a + r, b + r * (a + r)
    dominant = (np.abs(r) ** 3 > 8 * np.abs(c)) & (np.abs(beta) < np.abs(r) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        g_v = -c / np.where(dominant, r, 1.0)
        beta = np.where(dominant, (g_v - b) / np.where(dominant, r, 1.0), beta)
        gamma = np.where(dominant, g_v, gamma)
    return np.maximum(r, _quadratic_max_real(beta, gamma))


def _quadratic_max_real(b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``max Re s`` over the roots of ``s² + b s + c``."""
    b, c = np.broadcast_arrays(np.asarray(b, dtype=float), np.asarray(c, dtype=float))
    d = b * b - 4 * c
    sq = np.sqrt(np.maximum(d, 0.0))
    # Roots as −(b ± √d)/2 without cancellation: the larger-magnitude one first, the other by Vieta.
    big = -(b + np.copysign(sq, b)) / 2
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        small = np.where(big != 0, c / np.where(big != 0, big, 1), 0.0)
    real = np.maximum(big, small)
    return np.where(d >= 0, real, -b / 2)


def observer_decay(L_s: np.ndarray, lam) -> np.ndarray:
    """Achieved decay ``−max Re eig(A_s − λ L_s C_s)`` (1/s) for each λ (any shape)."""
    lam = np.asarray(lam, dtype=float)
    l1, l2, l3 = np.asarray(L_s, dtype=float)
    return -_cubic_max_real(lam * l1, lam * l2, lam * l3)


def controller_decay(K_s: np.ndarray, lam) -> np.ndarray:
    """Achieved decay ``−max Re eig(A_0s + λ B_0s K_s)`` (1/s) for each λ (any shape)."""
    lam = np.asarray(lam, dtype=float)
    k1, k2 = np.asarray(K_s, dtype=float)
    return -_quadratic_max_real(-lam * k2, -lam * k1)


# --------------------------------------------------------------------------------------------------
# Decay over a whole interval of eigenvalues (exact, for fleets whose spectrum is not listed)
# --------------------------------------------------------------------------------------------------


def _affine_min(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min over λ ∈ [lo, hi] of ``a + b λ``."""
    return np.minimum(a + b * lo, a + b * hi)


def decays_at_least(L_s: np.ndarray, K_s: np.ndarray, alpha, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Whether ``decay ≥ α`` holds for *every* λ in ``[lo, hi]`` (observer, controller), exactly.

    ``decay ≥ α`` at λ means the shifted polynomial ``p(s − α)`` is Hurwitz. Its coefficients are
    affine in λ, so Routh–Hurwitz over an interval needs the affine conditions at the two ends and
    the one quadratic condition (cubic: ``c2 c1 > c0``) at the ends and at its vertex.
    """
    alpha, lo, hi = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (alpha, lo, hi)))
    l1, l2, l3 = np.asarray(L_s, dtype=float)
    k1, k2 = np.asarray(K_s, dtype=float)
    # observer: q(s) = s³ + c2 s² + c1 s + c0 with c_k = a_k + b_k λ
    a2, b2 = -3 * alpha, l1
    a1, b1 = 3 * alpha**2, l2 - 2 * alpha * l1
    a0, b0 = -alpha**3, l1 * alpha**2 - l2 * alpha + l3
    A, B, C = b2 * b1, a2 * b1 + a1 * b2 - b0, a2 * a1 - a0  # c2 c1 − c0 = A λ² + B λ + C
    g = np.minimum(A * lo**2 + B * lo + C, A * hi**2 + B * hi + C)
    with np.errstate(invalid="ignore", divide="ignore"):
        vertex = np.clip(-B / (2 * A), lo, hi)
    g = np.where(A > 0, np.minimum(g, A * vertex**2 + B * vertex + C), g)
    obs = (_affine_min(a2, b2, lo, hi) > 0) & (_affine_min(a0, b0, lo, hi) > 0) & (g > 0)
    # controller: s² + (−2α − λ k2) s + (α² + λ (k2 α − k1))
    ctl = (_affine_min(-2 * alpha, -k2, lo, hi) > 0) & (_affine_min(alpha**2, k2 * alpha - k1, lo, hi) > 0)
    return obs, ctl


def interval_decay(L_s: np.ndarray, K_s: np.ndarray, lo, hi, iterations: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """The least decay over every λ in ``[lo, hi]`` (observer, controller; 1/s), by bisection on
    α with :func:`decays_at_least` — a rigorous lower bound on the decay at any eigenvalue inside."""
    lo, hi = np.broadcast_arrays(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
    out = []
    for decay, part in ((observer_decay(L_s, lo), 0), (controller_decay(K_s, lo), 1)):
        top = np.minimum(decay, (observer_decay(L_s, hi), controller_decay(K_s, hi))[part])  # ≥ the least
        bottom = top - 1.0
        for _ in range(64):  # widen until the test holds at the bottom
            ok = decays_at_least(L_s, K_s, bottom, lo, hi)[part]
            if ok.all():
                break
            bottom = np.where(ok, bottom, top - 2 * (top - bottom))
        for _ in range(iterations):
            mid = (bottom + top) / 2
            ok = decays_at_least(L_s, K_s, mid, lo, hi)[part]
            bottom, top = np.where(ok, mid, bottom), np.where(ok, top, mid)
        out.append(bottom)
    return out[0], out[1]


# --------------------------------------------------------------------------------------------------
# Matrix exponential (NumPy only)
# --------------------------------------------------------------------------------------------------

_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152  # Higham (2005): the [13/13] Padé approximant is exact to rounding below this norm


def expm(A: np.ndarray) -> np.ndarray:
    """``exp(A)`` of a square matrix or a stack of them (``(..., n, n)``), NumPy only.

    Scaling and squaring with the [13/13] Padé approximant (N. J. Higham, "The scaling and squaring
    method for the matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26, 2005): the
    algorithm of ``scipy.linalg.expm`` for large norms, used at every norm here for simplicity.
    """
    A = np.asarray(A, dtype=float)
    norm = np.max(np.sum(np.abs(A), axis=-2), axis=-1)  # 1-norm of each matrix
    s = int(max(0, np.ceil(np.log2(max(float(np.max(norm)), 1e-300) / _THETA13))))
    A = A / 2.0**s
    b = _PADE13
    eye = np.broadcast_to(np.eye(A.shape[-1]), A.shape)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    E = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        E = E @ E
    return E
