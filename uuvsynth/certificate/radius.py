"""certificate — spectral radii and when they prove stability: one rule, one ARPACK helper.

Every certificate of a periodic loop (a schedule's monodromy, the network's lifted period map, its
second-moment map under loss) ends in the spectral radius ρ of one linear map and the test
``ρ < limit``. How ρ was obtained (:class:`Method`) decides the limit (:func:`stability_limit`): an
eigenvalue solver on the formed matrix gives ρ to rounding and the limit is 1; ARPACK's ρ is
accurate to ``ARNOLDI_TOL`` relative, so it must stay below ``1 − ARNOLDI_MARGIN``, a hundred times
that, and an inaccurate ρ near 1 is never certified.

A map too large to form is handed to :func:`arnoldi_radius`, whose policy is the same for every map:

1. ARPACK is asked for the dominant eigenvalue alone (``k = 1``), for ``ARNOLDI_FIRST`` restarts
   of the caller's Krylov basis: a separated dominant eigenvalue (a monodromy's, usually; the
   Perron root of a second-moment map) converges fastest so, and ARPACK keeps a complex pair
   together.
2. Failing that, a Ritz pair verified clearly above 1 may end the test (:func:`verified_above_one`
   states what it proves: never a certificate) — a diverging loop is told cheaply.
3. Failing that, ``k = 1`` again from the same start for ``ARNOLDI_RESTARTS`` restarts: a dominant
   eigenvalue that is separated but slow (a large union component's monodromy, one eigenvalue per
   near-λ_min mode close below it).
4. Failing that, the leading eigenvalues cluster (conjugate pairs of nearly equal modulus, as a
   large fleet's lifted map has them): ARPACK is asked for the ``CLUSTER_EIGS`` largest in a basis of
   ``CLUSTER_BASIS`` (or the caller's, if larger) for ``ARNOLDI_RESTARTS`` restarts.
5. Failing that, ρ is not resolved: :class:`Radius` says after how many products — not certified.

A converged eigenvalue's modulus is a lower bound on ρ, so a ``k = 1`` answer at or above the limit
refutes at once. One below it could be a member of a cluster below the top (measured: ``k = 1`` in
a 200-vector basis returned a 1,000-follower lifted map's second pair, 1.00855 for 1.00857), so it
certifies only once confirmed: the ``CONFIRM_EIGS`` largest (then, failing that, the cluster of
step 4) must converge with none above it beyond ARPACK's accuracy; then the ``k = 1`` value stands,
else the confirming set's largest. Steps 3 and 4 and the confirmation are skipped by a search that
only asks whether ρ is below the limit (``thorough=False``).

A time budget, when given, bounds the whole and ends in "not resolved" rather than a hang.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import Enum

import numpy as np

ARNOLDI_TOL = 1e-6  # relative accuracy of ρ asked of ARPACK
ARNOLDI_MARGIN = 1e-4  # ρ by ARPACK must stay below 1 − this: a hundred times its accuracy
ARNOLDI_BASIS = 60  # Krylov vectors of the first attempt unless the caller gives its own
ARNOLDI_FIRST = 8  # restarts of the first attempt (k = 1) ...
ARNOLDI_RESTARTS = 20  # ... and of the thorough ones (k = 1 again, then k = CLUSTER_EIGS)
CLUSTER_EIGS = 12  # eigenvalues the last attempt converges ...
CLUSTER_BASIS = 150  # ... in a Krylov basis of at least this many vectors
CONFIRM_EIGS = 4  # eigenvalues that must converge, none above a k = 1 answer, before it certifies


class Method(str, Enum):
    """How a spectral radius was obtained (str-valued: documents carry it as it is)."""

    DENSE = "dense"  # eigenvalues of the formed matrix
    ARNOLDI = "Arnoldi"  # ARPACK on the map applied to vectors
    MODAL_ARNOLDI = "modal Arnoldi"  # ARPACK on a schedule's exact modal transitions (large union components)


def stability_limit(method: Method) -> float:
    """What ρ must stay below to prove stability: 1 when formed, ``1 − ARNOLDI_MARGIN`` by ARPACK."""
    return 1.0 if method is Method.DENSE else 1.0 - ARNOLDI_MARGIN


@dataclass(frozen=True)
class Radius:
    """ρ of one linear map, how it was obtained, and what is known when it was not resolved.

    Attributes
    ----------
    rho : float or None
        The spectral radius; None when not resolved (a time budget spent, ARPACK did not converge).
    method : Method
    size : int
        Dimension of the map.
    products : int
        Applications of the map (ARPACK).
    bound : float or None
        A verified lower bound ``|μ| > 1`` when the early stop ended the test (:func:`verified_above_one`):
        then ``rho`` is that bound and the test is not certified.
    residual : float or None
        ``‖Φx − μx‖ / ‖x‖`` of the verified pair.
    why : str
        Why ρ is not resolved (empty when it is).
    """

    rho: float | None
    method: Method = Method.DENSE
    size: int = 0
    products: int = 0
    bound: float | None = None
    residual: float | None = None
    why: str = ""

    @property
    def limit(self) -> float:
        return stability_limit(self.method)

    @property
    def resolved(self) -> bool:
        return self.rho is not None

    @property
    def stable(self) -> bool | None:
        """Whether ``ρ < limit`` (None: not resolved); a verified bound above 1 is never stable."""
        if self.rho is None:
            return None
        return self.bound is None and self.rho < self.limit

    def unresolved(self) -> str:
        """What is known of an unresolved ρ, in words: ``not resolved after k products (why)``."""
        return f"not resolved after {self.products:,} products ({self.why})" if self.why else \
            f"not resolved after {self.products:,} products"


def dense_radius(M: np.ndarray) -> np.ndarray:
    """Spectral radius of each matrix over the last two axes, by ``eigvals``."""
    return np.max(np.abs(np.linalg.eigvals(M)), axis=-1)


class _Spent(Exception):
    """The time budget ran out inside ARPACK."""


def arnoldi_radius(matvec, size: int, *, v0: np.ndarray | None = None, basis: int = ARNOLDI_BASIS,
                   budget: float | None = None, thorough: bool = True, method: Method = Method.ARNOLDI) -> Radius:
    """ρ of the linear map ``matvec`` (real vectors of length ``size``), by the policy of the module docstring.

    Parameters
    ----------
    matvec : callable
        ``x ↦ Φx`` on real vectors (complex ones are split here).
    size : int
    v0 : ndarray, optional
        ARPACK's starting vector (default: a seeded random one, so the answer is reproducible).
    basis : int
        Krylov vectors of the first attempt.
    budget : float, optional
        Seconds the whole may take.
    thorough : bool
        False: stop after the first attempt and the early stop (a search that only asks whether ρ is
        below the limit).
    method : Method
        What the result is labelled (``MODAL_ARNOLDI`` for a schedule's modal transitions).
    """
    count = [0]
    deadline = None if budget is None else time.perf_counter() + budget

    def apply(x):
        x = np.asarray(x).ravel()
        if np.iscomplexobj(x):
            return apply(x.real) + 1j * apply(x.imag)
        if deadline is not None and time.perf_counter() > deadline:
            raise _Spent
        count[0] += 1
        return matvec(x)

    if size < 4:  # below ARPACK's minimum: formed
        Phi = np.column_stack([matvec(e) for e in np.eye(size)])
        return Radius(float(dense_radius(Phi)), Method.DENSE, size, size)
    v0 = np.random.default_rng(0).standard_normal(size) if v0 is None else v0
    spent = f"the {budget:g} s budget was spent" if budget is not None else ""
    limit = stability_limit(method)
    cluster = (CLUSTER_EIGS, max(basis, CLUSTER_BASIS))
    try:
        rho = _arpack(apply, size, v0, 1, basis, ARNOLDI_FIRST)
        if rho is None:
            found = verified_above_one(apply, size, v0)
            if found is not None:
                return Radius(found[0], method, size, count[0], bound=found[0], residual=found[1])
        if rho is None and thorough:
            rho = _arpack(apply, size, v0, 1, basis, ARNOLDI_RESTARTS)
        if rho is not None and (rho >= limit or not thorough):
            return Radius(rho, method, size, count[0])  # refuted by one eigenvalue (or a search's answer)
        for k, ncv in ((CONFIRM_EIGS, basis), cluster) if thorough else ():
            top = _arpack(apply, size, v0, k, ncv, ARNOLDI_RESTARTS)
            if top is not None:
                confirmed = rho is not None and top <= rho * (1 + ARNOLDI_TOL)
                return Radius(rho if confirmed else top, method, size, count[0])
    except _Spent:
        return Radius(None, method, size, count[0], why=spent)
    return Radius(None, method, size, count[0], why="ARPACK did not converge")


def _arpack(apply, size: int, v0: np.ndarray, k: int, basis: int, restarts: int) -> float | None:
    """``max |λ|`` over ARPACK's ``k`` largest converged eigenvalues, or None when it did not converge."""
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

    op = LinearOperator((size, size), matvec=apply, dtype=float)
    try:
        vals = eigs(op, k=max(1, min(k, size - 3)), which="LM", tol=ARNOLDI_TOL, ncv=min(size - 1, basis),
                    return_eigenvectors=False, v0=v0, maxiter=restarts)
    except ArpackNoConvergence:
        return None
    return float(np.max(np.abs(vals)))


def verified_above_one(period, size: int, v0: np.ndarray) -> tuple[float, float] | None:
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
