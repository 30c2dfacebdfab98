"""LMI synthesis (SPEC A6) against the exact solution of its Riccati equations and the paper's inequalities."""

from __future__ import annotations

import itertools

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sla

from uuvsynth.errors import InfeasibleError, SolverError
from uuvsynth.io.config import DesignSettings
from uuvsynth.lmi import synthesis
from uuvsynth.lmi.channel import A_0s, A_s, B_0s, C_s, lift
from uuvsynth.lmi.synthesis import LmiResult, synthesize

# The paper switching set's λ̄: λ_min of G1, a path of 4 pinned at one end, whose H has the eigenvalues
# 2 − 2 cos((2k − 1) π / 9), k = 1…4 (the path's Laplacian with a Dirichlet end): the least is k = 1.
LAMBDA_BAR = 2 - 2 * np.cos(np.pi / 9)
EPS = np.finfo(float).eps


def _lqr_poles(n: int, alpha: float, mu: float) -> np.ndarray:
    """Closed-loop poles of the LQR problem for a chain of n integrators shifted by α, Q = I, R = 1/μ.

    The poles are the left-half-plane roots of the return difference ``a(s)a(−s) + μ Σ_k b_k(s)b_k(−s)``
    with ``a = (s − α)ⁿ`` and ``b_k = (s − α)^k``, k < n. In ``w = (s − α)(−s − α) = α² − s²`` it is
    ``wⁿ + μ(w^{n−1} + … + 1)``, whose n roots are simple; with ``w = μ^{1/n} v`` its coefficients are
    ``[1, k^{n−1}, …, k, 1]``, ``k = μ^{1/n}``, all of order one. Newton polishes the roots elementwise, so
    no digit depends on the BLAS. No root is real and positive (all coefficients are), so
    ``s = −√(α² − w)`` (principal root) is the stable pole for each w.
    """
    k = mu ** (1.0 / n)
    coef = k ** np.arange(n, -1, -1.0)
    coef[0] = 1.0
    v = np.roots(coef).astype(complex)
    dcoef = np.polyder(coef)
    for _ in range(3):
        v = v - np.polyval(coef, v) / np.polyval(dcoef, v)
    return -np.sqrt(alpha * alpha - k * v)


def exact_gains(lam: float, alpha_o: float, alpha_c: float, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """L_s (3,) and K_s (2,) of the stabilising solutions of the two per-channel AREs of SPEC A6.

    The observer ARE is the LQR problem of the dual pair ``((A_s + α_o I)ᵀ, C_sᵀ)`` — a chain of three
    integrators shifted by α_o — with ``Q = γI``, ``R = 1/(2λ₀)``; the controller ARE that of
    ``(A_0s + α_c I, B_0s)``, a chain of two. So ``μ = Q/R = 2λ₀γ`` for both, and the stable poles
    shifted by −α are the roots of ``A_s − 2λ₀ L_s C_s``, ``s³ + 2λ₀(l1 s² + l2 s + l3)``, and of
    ``A_0s + 2λ₀ B_0s K_s``, ``s² − 2λ₀(k2 s + k1)`` (see uuvsynth.lmi.channel). All poles lie in the open
    left half-plane, so every coefficient of ``∏(s − s_i)`` is a sum of terms of one sign: the gains
    are exact to a few ulps, whatever λ₀ — unlike a Hamiltonian Schur method at R = 1/(2λ₀) = 5·10⁵.
    """
    mu = 2 * lam * gamma
    c_o = np.poly(_lqr_poles(3, alpha_o, mu) - alpha_o).real[1:] / (2 * lam)
    c_c = np.poly(_lqr_poles(2, alpha_c, mu) - alpha_c).real[1:] / (2 * lam)
    return c_o, -c_c[::-1]


def margin_bias(r: LmiResult) -> np.ndarray:
    """First-order change of ``Y⁻¹`` (P_o, resp. Q), shape (n, n), caused by the LMI's strictness margin ε.

    In the normalised variable ``Ỹ = Y/λ₀`` (λ₀ → 1, γ̃ = γλ₀) the constraint ``T F(Ỹ) T ≼ −εI``,
    ``T = blockdiag(diag(D), cI)``, is ``F ≼ −εT⁻²``; its Schur complement is exactly the Riccati
    inequality ``ỸÃ + ÃᵀỸ − 2S + εD⁻² + γ_ε Ỹ² ≼ 0``, ``Ã = A + αI``, ``γ_ε = γ̃/(1 − εγ̃/c²)``. Its
    log-det maximiser is its Loewner-largest solution: the ARE with the constant term raised by εD⁻²
    and γ̃ by ``γ_ε − γ̃``. To first order ``δỸ M + Mᵀ δỸ = −(εD⁻² + (γ_ε − γ̃)Ỹ²)``, ``M = Ã + γ̃Ỹ``, and
    ``δ(Y⁻¹) = −Y⁻¹ δY Y⁻¹``. This is the bias every design carries by construction; its size is the
    problem's conditioning (the inverse of the Lyapunov operator of M, and the balancing D, c).
    """
    Yt = r.Y / r.lambda0
    g = r.gamma * r.lambda0
    eps, c = r.margin, r.block_scale
    E = eps * np.diag(r.scaling ** -2.0) + (g / (1 - eps * g / c**2) - g) * Yt @ Yt
    M = r.A + r.alpha * np.eye(len(Yt)) + g * Yt
    dYt = sla.solve_continuous_lyapunov(M.T, -E)  # Mᵀ X + X M = −E
    Pt = np.linalg.inv(Yt)
    return -(Pt @ dYt @ Pt) / r.lambda0


def gain_allowances(syn) -> tuple[np.ndarray, np.ndarray]:
    """How far the channel gains may be from the exact ones, entrywise, shapes (3,), (2,).

    Twice the first-order margin bias: the solver stops within its tolerance (ε/10) of the optimum of
    the ε-problem, relative to data that grow with γλ₀, and the second-order terms are smaller still
    (over λ₀ ∈ [1e-6, 100], α ∈ [0, 4], γ ∈ [0.1, 10] the bias measured 0.9–1.3 times the prediction,
    Clarabel and SCS alike). Plus rounding of ``L = Y⁻¹Cᵀ``: eps·cond(Y) relative.
    """
    m = len(syn.observer.Y) // 3  # 1, or 5 with formulation: full (then the channel entries)
    dL = np.abs(margin_bias(syn.observer) @ lift(C_s, m).T)[::m, 0]
    dK = np.abs(lift(B_0s, m).T @ margin_bias(syn.controller))[0, ::m]
    round_L = EPS * np.linalg.cond(syn.observer.Y) * np.abs(syn.L_s)
    round_K = EPS * np.linalg.cond(syn.controller.Y) * np.abs(syn.K_s)
    return 2 * dL + round_L, 2 * dK + round_K


def assert_exact_gains(syn, lam: float, alpha_o: float, alpha_c: float, gamma: float) -> None:
    """uuvsynth's channel gains equal the exact ARE gains up to the margin's bias (gain_allowances)."""
    L_ref, K_ref = exact_gains(lam, alpha_o, alpha_c, gamma)
    tol_L, tol_K = gain_allowances(syn)
    assert np.all(np.abs(syn.L_s - L_ref) <= tol_L), (syn.L_s - L_ref, tol_L)
    assert np.all(np.abs(syn.K_s - K_ref) <= tol_K), (syn.K_s - K_ref, tol_K)
    # The allowance follows the design's own balancing, so it must not hide a badly balanced LMI: within
    # a thousand margins relative (unbalanced, the bias reached 10⁶ margins at α = 4; docs/decisions.md,
    # "Balanced LMIs").
    cap = 1e3 * syn.observer.margin
    assert np.all(tol_L < cap * np.abs(L_ref)) and np.all(tol_K < cap * np.abs(K_ref))


def rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - b) / np.abs(b)))


GRID = list(itertools.product([0.05, LAMBDA_BAR, 1.0, 5.0], [0.0, 0.5, 2.0, 4.0], [0.1, 1.0, 10.0]))


@pytest.mark.parametrize("lam,alpha,gamma", GRID)
def test_lmi_equals_are(lam, alpha, gamma):
    s = DesignSettings(observer_decay=alpha, controller_decay=alpha / 2, gamma=gamma)
    assert_exact_gains(synthesize(lam, s), lam, alpha, alpha / 2, gamma)


@pytest.mark.parametrize(
    "strict,L_ref,K_ref",
    [  # SPEC A6, "Reference values": the published table the design must reproduce
        (True, [7.2232, 5.7930, 2.0360], [-2.0360, -4.5854]),
        (False, [50.027, 201.31, 270.12], [-6.4304, -9.9311]),
    ],
    ids=["paper-strict", "default"],
)
def test_spec_reference_table(strict, L_ref, K_ref):
    s = DesignSettings(paper_strict=strict)
    syn = synthesize(LAMBDA_BAR, s)
    # The table is rounded to five significant digits: half a unit of the fifth is ≤ 5e-5 relative.
    assert rel(syn.L_s, L_ref) < 5e-5
    assert rel(syn.K_s, K_ref) < 5e-5
    # The same table validates the exact reference, independently of uuvsynth.
    L_x, K_x = exact_gains(LAMBDA_BAR, s.alpha_o, s.alpha_c, s.gamma)
    assert rel(L_x, L_ref) < 5e-5 and rel(K_x, K_ref) < 5e-5


@pytest.mark.slow
@pytest.mark.parametrize("lam,alpha,gamma", [(LAMBDA_BAR, 2.0, 1.0), (1.0, 0.0, 1.0), (0.3, 1.0, 5.0)])
def test_channel_and_full_formulations_agree(lam, alpha, gamma):
    base = {"observer_decay": alpha, "controller_decay": alpha / 4, "gamma": gamma}
    ch = synthesize(lam, DesignSettings(**base))
    full = synthesize(lam, DesignSettings(formulation="full", **base))
    assert full.observer.Y.shape == (15, 15) and full.controller.Y.shape == (10, 10)
    # Five decoupled copies of the channel LMI with the same margin: the same bias, so the same
    # allowance against the exact gains, for each formulation.
    assert_exact_gains(ch, lam, alpha, alpha / 4, gamma)
    assert_exact_gains(full, lam, alpha, alpha / 4, gamma)
    # The full gains are the lifted exact gains entry by entry; an off-block entry may be as large as
    # the allowance of its state group (it comes from the same solver tolerance).
    L_ref, K_ref = exact_gains(lam, alpha, alpha / 4, gamma)
    tol_L, tol_K = gain_allowances(ch)
    assert np.all(np.abs(full.L - lift(L_ref[:, None])) <= np.kron(tol_L[:, None], np.ones((5, 5))))
    assert np.all(np.abs(full.K - lift(K_ref[None, :])) <= np.kron(tol_K[None, :], np.ones((5, 5))))
    assert full.L.shape == (15, 5) and full.K.shape == (5, 10)


@pytest.mark.parametrize("lam,alpha,gamma", [(LAMBDA_BAR, 2.0, 1.0), (0.05, 0.0, 0.1), (5.0, 4.0, 10.0)])
def test_paper_riccati_inequalities_hold(lam, alpha, gamma):
    """(62)/(80) and (63)/(81) in their original, unbalanced Riccati form, from the returned numbers.

    Rounding allowance: ``Y⁻¹`` is accurate to eps·cond(Y) relative, and the residual is linear plus
    quadratic in it, so its error is below ``δ = 2·eps·cond(Y)·Σ‖term‖`` (to first order). "Strictly
    negative" means below −δ: a sign that rounding cannot have produced.
    """
    syn = synthesize(lam, DesignSettings(observer_decay=alpha, controller_decay=alpha, gamma=gamma))
    P_o = np.linalg.inv(syn.observer.Y)
    Q = np.linalg.inv(syn.controller.Y)
    for Y, M, terms in (
        (syn.observer.Y, P_o,
         (A_s @ P_o, P_o @ A_s.T, -2 * lam * P_o @ C_s.T @ C_s @ P_o, 2 * alpha * P_o, gamma * np.eye(3))),
        (syn.controller.Y, Q,
         (A_0s.T @ Q, Q @ A_0s, -2 * lam * Q @ B_0s @ B_0s.T @ Q, 2 * alpha * Q, gamma * np.eye(2))),
    ):
        R = sum(terms)
        delta = 2 * EPS * np.linalg.cond(Y) * sum(np.abs(t).max() for t in terms)
        assert np.abs(R - R.T).max() <= delta
        assert np.linalg.eigvalsh(M)[0] > 0
        # Strictly negative; min-gain sits near the ARE boundary, so the margin is small but real.
        assert np.linalg.eigvalsh((R + R.T) / 2)[-1] < -delta
    # L = P⁻¹Cᵀ is what synthesize computes, by a solve instead of an inverse: both eps·cond(Y).
    np.testing.assert_allclose(syn.L_s, (P_o @ C_s.T).ravel(), rtol=4 * EPS * np.linalg.cond(syn.observer.Y))
    np.testing.assert_allclose(syn.K_s, (-B_0s.T @ Q).ravel(), rtol=4 * EPS * np.linalg.cond(syn.controller.Y))


def test_feasibility_objective_is_stabilising():
    syn = synthesize(LAMBDA_BAR, DesignSettings(objective="feasibility"))
    lam = np.array([LAMBDA_BAR, 1.0, 10.0])
    obs = A_s[None] - lam[:, None, None] * np.outer(syn.L_s, C_s[0])[None]
    ctl = A_0s[None] + lam[:, None, None] * np.outer(B_0s[:, 0], syn.K_s)[None]
    assert np.max(np.linalg.eigvals(obs).real) <= -2.0
    assert np.max(np.linalg.eigvals(ctl).real) <= -0.5


def test_min_gain_is_smaller_than_a_feasible_point():
    """log det max picks the smallest P_o (largest P): its gains are no larger than any other solution's."""
    best = synthesize(LAMBDA_BAR, DesignSettings())
    other = synthesize(LAMBDA_BAR, DesignSettings(objective="feasibility"))
    P_best, P_other = np.linalg.inv(best.observer.Y), np.linalg.inv(other.observer.Y)
    # P_best sits above the minimal (stabilising) P by the margin's bias; twice it, as for the gains.
    slack = 2 * np.linalg.norm(margin_bias(best.observer), 2)
    assert np.linalg.eigvalsh(P_other - P_best)[0] > -slack


def test_lambda0_is_a_dpp_parameter_and_the_problem_is_reused():
    synthesize(0.3, DesignSettings())
    before = synthesis._riccati_lmi.cache_info()
    syn = synthesize(0.7, DesignSettings(observer_decay=1.0))
    after = synthesis._riccati_lmi.cache_info()
    assert after.misses == before.misses and after.hits >= before.hits + 2
    S = (C_s.T @ C_s).tobytes()
    lmi = synthesis._riccati_lmi(S, 3, "min-gain")
    assert lmi.problem.is_dcp(dpp=True)
    assert syn.lambda0 == 0.7 and syn.observer.lambda0 == 0.7


def test_scs_solver_gives_the_same_gains_loosely():
    s = DesignSettings(solver="SCS", tolerance=1e-7)
    syn = synthesize(LAMBDA_BAR, s)
    assert syn.observer.status in ("optimal", "optimal_inaccurate")
    # "Loosely": the margin is 1e-6 here, so the bias (and the allowance) is a hundred times Clarabel's.
    assert_exact_gains(syn, LAMBDA_BAR, 2.0, 0.5, 1.0)


def test_nonpositive_lambda0_is_infeasible():
    with pytest.raises(InfeasibleError, match="no positive eigenvalue"):
        synthesize(0.0, DesignSettings())


@pytest.mark.parametrize("status,error", [(cp.INFEASIBLE, InfeasibleError), (cp.UNBOUNDED, SolverError)])
def test_solver_status_mapping(monkeypatch, status, error):
    # A real solve cannot be made to return these on demand; the mapping is what is tested.
    def fake_solve(self, *args, **kwargs):
        self._status = status

    monkeypatch.setattr(cp.Problem, "solve", fake_solve)
    with pytest.raises(error, match=status):
        synthesize(LAMBDA_BAR, DesignSettings())


def test_solver_exception_becomes_solver_error(monkeypatch):
    def broken(self, *args, **kwargs):
        raise cp.error.SolverError("Solver 'CLARABEL' failed.")

    monkeypatch.setattr(cp.Problem, "solve", broken)
    with pytest.raises(SolverError, match="solver CLARABEL failed"):
        synthesize(LAMBDA_BAR, DesignSettings())


WIDE = list(itertools.product([1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0, 1e2],
                              [0.0, 0.5, 2.0, 4.0], [0.1, 1.0, 10.0]))


# The two ends of the six decades (the worst conditioned) in the quick loop, the decades between: slow.
@pytest.mark.parametrize("lam,alpha,gamma", [p if p[0] in (1e-6, 1e2) else pytest.param(*p, marks=pytest.mark.slow)
                                             for p in WIDE])
def test_lmi_equals_are_over_six_decades_of_lambda0(lam, alpha, gamma):
    """The reference is exact at every λ₀ (exact_gains); scipy's Schur method is not a reference here:
    at λ₀ = 1e-6, α = 4 its own ARE residual is 3e3 against terms of 7e10, and varies with the BLAS."""
    syn = synthesize(lam, DesignSettings(observer_decay=alpha, controller_decay=alpha / 2, gamma=gamma))
    assert_exact_gains(syn, lam, alpha, alpha / 2, gamma)


def test_a_ring_of_100_pinned_once_designs_and_certifies():
    """λ0 ≈ 9.1e-4: before the normalisation the observer LMI came back inaccurate and was rejected."""
    from uuvsynth.io.config import parse_topology
    from uuvsynth.study.design import design

    n = 100
    top = parse_topology({"followers": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)], "leader": [1]}, "r.yaml")
    d = design(top)
    H = 2 * np.eye(n) - np.roll(np.eye(n), 1, axis=1) - np.roll(np.eye(n), -1, axis=1)
    H[0, 0] += 1  # the pin
    assert d.analysis.lambda0 == pytest.approx(np.linalg.eigvalsh(H)[0], rel=1e-9)
    assert d.certificate.certified, d.certificate.reasons
    assert d.synthesis.observer.status == "optimal"


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["channel", "full"])
@pytest.mark.parametrize("strict", [False, True], ids=["default", "paper-strict"])
def test_the_solver_sees_the_lmi_the_certificate_rebuilds(formulation, strict):
    """The compiled problem keeps ``S`` constant, so it is ``T F T`` only if the balancing ``D`` is 1
    on the entries of ``S`` in every channel; otherwise the certificate (SPEC A7.1) checks another
    matrix than the solver was given — the full formulation failed its residual check that way."""
    s = DesignSettings(paper_strict=strict, formulation=formulation)
    channels = 5 if formulation == "full" else 1
    for solve in (synthesis.observer_lmi, synthesis.controller_lmi):
        r = solve(LAMBDA_BAR, s, channels)
        lmi = synthesis._riccati_lmi(np.ascontiguousarray(r.S).tobytes(), r.S.shape[0], s.objective)
        n2 = 2 * r.S.shape[0]
        # `F << −εI` is stored as PSD(−εI − F): recover the solver's F at its own solution.
        F_solver = -r.margin * np.eye(n2) - lmi.problem.constraints[0].expr.value
        F_cert = synthesis.lmi_matrix(r.Y / r.lambda0, r.A, r.S, 1.0, r.alpha, r.gamma * r.lambda0,
                                      r.scaling, r.block_scale)
        # Same products of the same numbers in another order: rounding, a few n·eps of the largest entry
        # (the gap before the fix was 2·(D_k² − 1) ≈ 1e-9 to 1e-7, the channel asymmetry of a rough solve).
        tol = 16 * n2 * np.finfo(float).eps * np.abs(F_cert).max()
        assert np.abs(F_solver - F_cert).max() <= tol, solve.__name__
