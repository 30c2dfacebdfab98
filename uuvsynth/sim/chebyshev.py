"""sim — a matrix-valued function of a symmetric structure matrix H, applied without diagonalising H.

The exact step map of the linear fleet over one step is ``W(H)`` with ``W(λ)`` the small step map
of the decoupled block ``A0 + λ A1`` (:class:`uuvsynth.sim.integrate.ExactLinear`). ``H`` is
symmetric with its spectrum in ``[0, g]`` (``g`` Gershgorin's bound), so with ``H = V Λ Vᵀ``,
``W(H) = (V ⊗ I) diag W(λ_k) (Vᵀ ⊗ I)`` and, for any polynomial ``p``,
``‖W(H) − p(H)‖₂ = max_k ‖W(λ_k) − p(λ_k)‖₂ ≤ sup over [0, g] of ‖W − p‖₂``: a polynomial that is
uniformly close to ``W`` on ``[0, g]`` is as close on the fleet, whatever V is. ``W`` is entire in
λ, so its Chebyshev series on ``[0, g]`` converges faster than geometrically, and
``p(H) Z`` costs one sparse product with H per degree (Clenshaw's recurrence): a polynomial
Krylov method on H itself, with no 0.8 GB eigenvector matrix at 10⁴ followers.

Error. Row ``a`` of ``W`` is one term of the result (the flow of one state component, or the
response to one input coefficient), so each row is fitted to its own size ``S_a = max_j ‖c_j[a]‖``,
down to ``τ_a = TOL S_a + NOISE max_b S_b``: the second term is the floor of the samples themselves
(an ``expm`` of ``A h`` is accurate to about ``ε ‖A h‖`` of ``‖W‖``, for the dense eigendecomposition
path as much as here; long steps of stiff gains reach ``‖A h‖ ≈ 10⁴`` and ``‖W‖ ≈ 10³``).
:func:`fit` interpolates ``W`` at ``M`` Chebyshev points (coefficients by one FFT), doubling ``M``
until, in every row, every coefficient of the last quarter is below ``τ_a / 4`` (resolved: ``W`` is
entire, so past that its coefficients fall faster than geometrically, to the samples' noise), and
keeps the shortest head beyond which every coefficient is below ``τ_a / 4``: the truncation, about
the first discarded coefficient of a super-geometric tail, is below ``τ_a / 2`` (``|T_j| ≤ 1`` on
``[−1, 1]``). Clenshaw's recurrence carries each rounding error to the result with a Chebyshev
polynomial of the second kind; its rounding is estimated as ``m ε Σ_j ‖c_j[a]‖`` (the growth inside
``(−1, 1)``; up to ``m`` times more at the ends) and must stay below ``τ_a / 2`` too. So each step is
within ``Σ_a τ_a ‖Z_a‖`` of the exact one (``Z_a`` column a of Z). When a step cannot meet it (a
long step on a stiff loop), :func:`fit` returns None and the caller halves the step.
"""

from __future__ import annotations

import numpy as np

TOL = 1e-10  # per step, relative to each term's size: truncation and rounding each ≤ TOL / 2
NOISE = 1e-12  # and relative to the largest: W itself (an expm of ‖A h‖ up to 10⁴) is not more accurate
MAX_POINTS = 4096  # sample points of W: beyond this many the step is halved instead


def fit(W, g: float, tol: float = TOL) -> np.ndarray | None:
    """Chebyshev coefficients ``c_j`` (m, q, r): row ``a`` of ``Σ_j c_j T_j(2λ/g − 1)`` is within
    ``τ_a = tol S_a + NOISE max S`` of row ``a`` of ``W(λ)`` on ``[0, g]`` (module docstring).

    Parameters
    ----------
    W : callable
        ``W(λ)`` for λ of shape (M,), returning (M, q, r).
    g : float
        Upper end of the spectrum (lower end 0).

    Returns
    -------
    ndarray, shape (m, q, r), or None when the series needs more than ``MAX_POINTS`` points or its
    recurrence's rounding estimate exceeds ``τ_a / 2`` in some row.
    """
    M = 32
    while M <= MAX_POINTS:
        theta = np.pi * (np.arange(M) + 0.5) / M
        f = W(g * (1 + np.cos(theta)) / 2)
        # DCT-II by FFT of the mirrored samples: c_j = (2/M) Σ_i f_i cos(j θ_i)
        spectrum = np.fft.fft(np.concatenate([f, f[::-1]]), axis=0)[:M]
        c = np.real(spectrum * np.exp(-0.5j * np.pi * np.arange(M) / M)[:, None, None]) / M
        c[0] /= 2
        size = np.linalg.norm(c, axis=2)  # (M, q): each row of W, one term of the result, on its own
        S = size.max(axis=0)
        threshold = tol * S + NOISE * S.max()
        beyond = np.maximum.accumulate(size[::-1], axis=0)[::-1]  # beyond[j] = max_{k ≥ j} ‖c_k[a]‖
        if np.all(beyond[3 * M // 4] <= threshold / 4):
            m = max(1, int(np.max(np.argmax(beyond <= threshold / 4, axis=0))))
            rounding = m * np.finfo(float).eps * np.sum(size[:m], axis=0)
            return c[:m] if np.all(rounding <= threshold / 2) else None
        M *= 2
    return None


def apply(H, g: float, coefficients: np.ndarray, Z: np.ndarray, block: int = 16) -> np.ndarray:
    """``Σ_j T_j(2H/g − 1) Z c_j`` by Clenshaw's recurrence: one product with H per coefficient.

    Parameters
    ----------
    H : ndarray or scipy.sparse matrix, shape (n, n)
        Symmetric, spectrum in ``[0, g]``.
    coefficients : ndarray, shape (m, q, r)
    Z : ndarray, shape (n, P, q)
        Per node, P row vectors (runs × channels) acted on from the right by each ``c_j``.
    block : int
        Coefficients whose products ``Z c_j`` are formed together (one wide product instead of many
        narrow ones, which cost as much each).

    Returns
    -------
    ndarray, shape (n, P, r)
    """
    n, P, q = Z.shape
    m, _, r = coefficients.shape
    flat = Z.reshape(n * P, q)
    active = np.flatnonzero(np.any(flat != 0, axis=0))  # inputs absent from this step cost nothing
    if active.size == 0:  # a zero state and no input stay zero
        return np.zeros((n, P, r))
    flat, coefficients = flat[:, active], coefficients[:, active]
    b1, b2 = np.zeros((n, P * r)), np.zeros((n, P * r))
    for top in range(m - 1, 0, -block):
        js = np.arange(top, max(0, top - block), -1)  # descending, down to 1
        Zc = (flat @ coefficients[js].transpose(1, 0, 2).reshape(active.size, -1)).reshape(n, P, js.size, r)
        for k in range(js.size):  # b_j = Z c_j + 2 (2H/g − I) b_{j+1} − b_{j+2}
            b = H @ b1
            b *= 4.0 / g
            b -= b1
            b -= b1
            b -= b2
            b.reshape(n, P, r)[...] += Zc[:, :, k]
            b1, b2 = b, b1
    return ((flat @ coefficients[0]).reshape(n, P * r) + (2.0 / g) * (H @ b1) - b1 - b2).reshape(n, P, r)
