"""Exact propagation of large linear fleets without diagonalising H (issue 14 item 3: 10⁴ followers).

Above ``MODAL_LIMIT`` followers :class:`~uuvsynth.sim.integrate.ExactLinear` applies the step map
``W(H)`` as a Chebyshev series in H (:mod:`uuvsynth.sim.chebyshev`), each step within
``TOL ‖[state; inputs]‖_F``. The references here are independent: a dense ``scipy.linalg.expm`` of
the whole lifted fleet, written from SPEC A4/A5 (no uuvsynth code), and the dense modal path
(eigh of H), which shares no arithmetic with the series.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sl

from uuvsynth.io.config import parse_topology
from uuvsynth.io.scenario import DisturbanceTerm, VerifySettings
from uuvsynth.sim import chebyshev, integrate
from uuvsynth.sim.simulation import InitialState, Run, simulate_runs
from uuvsynth.study.design import design

EPS = np.finfo(float).eps
RUNS = (Run("linear", "deso"), Run("linear", "baseline"))
C1 = np.array([0.02, 0.01, 0.01, 0.001, 0.001])  # a constant current (m/s², rad/s²)
AMP, OMEGA = np.array([0.05, 0.05, 0.02, 0.01, 0.01]), 0.5  # and a wave, amplitude · sin(0.5 t)
TERMS = (DisturbanceTerm("constant", tuple(C1)), DisturbanceTerm("sinusoid", tuple(AMP), frequency=OMEGA))


def _ring(n: int, pin_every: int = 10):
    doc = {"followers": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)],
           "leader": list(range(1, n + 1, pin_every))}
    top = parse_topology(doc, f"ring{n}.yaml")
    return top, design(top)


def _ring_H(n: int, pin_every: int = 10) -> np.ndarray:
    """H = L + B of the ring, from its definition."""
    A = np.zeros((n, n))
    k = np.arange(n)
    A[k, (k + 1) % n] = A[(k + 1) % n, k] = 1.0
    return np.diag(A.sum(axis=1)) - A + np.diag((k % pin_every == 0).astype(float))


def _lifted(gains, law: str, n: int, start, velocity):
    """Per channel c, ``ż = M z`` on ``[p, v, p̂, v̂, d̂]`` (each n, component-major) and channel c's
    exosystem ``w = [1, t, sin ωt, cos ωt]``: (55)–(57) or (101) on (49), leader ramp (51)–(52)."""
    H = _ring_H(n)
    b = H.sum(axis=1)
    l1, l2, l3 = gains.L_s
    k1, k2 = gains.K_s if law == "deso" else gains.baseline_K_s
    I, Z = np.eye(n), np.zeros((n, n))
    S = np.zeros((4, 4))
    S[1, 0], S[2, 3], S[3, 2] = 1.0, OMEGA, -OMEGA
    n5, nz = 5 * n, 5 * n + 20
    u_x = np.block([[Z, Z, k1 * H, k2 * H, -I]]) if law == "deso" else np.block([[k1 * H, k2 * H, Z, Z, Z]])
    zeta = np.block([[-H, Z, H, Z, Z]])  # (56)
    M = np.zeros((nz, nz))
    M[0:n, n:2 * n] = I
    M[n:2 * n, :n5] = u_x
    if law == "deso":
        M[2 * n:3 * n, :n5] = -l1 * zeta
        M[2 * n:3 * n, 3 * n:4 * n] += I
        M[3 * n:4 * n, :n5] = u_x - l2 * zeta
        M[3 * n:4 * n, 4 * n:5 * n] += I
        M[4 * n:5 * n, :n5] = -l3 * zeta
    for c in range(5):
        u_w = np.stack([-k1 * b * start[c] - k2 * b * velocity[c], -k1 * b * velocity[c], 0 * b, 0 * b], axis=1)
        d_w = np.stack([np.full(n, C1[c]), 0 * b, np.full(n, AMP[c]), 0 * b], axis=1)
        w = slice(n5 + 4 * c, n5 + 4 * c + 4)
        M[n:2 * n, w] = u_w + d_w
        if law == "deso":
            M[3 * n:4 * n, w] = u_w
        M[w, w] = S
    return M


def _reference(M, p0: np.ndarray, h: float, steps: int):
    """States (steps + 1, 5n, 5) every h by one dense exponential, a bound on ``max_j ‖Φ_x^j‖₂`` of
    its state block (how far a step's error can grow: ``‖P‖₂ ≤ √(‖P‖₁ ‖P‖_∞)``), and ``‖M h‖₁``."""
    nz, n = M.shape[0], p0.shape[0]
    z = np.zeros((nz, 5))
    z[:n], z[2 * n:3 * n] = p0, p0  # p̂ = p, v = v̂ = d̂ = 0
    for c in range(5):
        z[5 * n + 4 * c:5 * n + 4 * c + 4, c] = [1.0, 0.0, 0.0, 1.0]
    Phi = sl.expm(M * h)
    states, growth, power = [z[:5 * n]], 1.0, np.eye(5 * n)
    for _ in range(steps):
        z = Phi @ z
        states.append(z[:5 * n])
        power = Phi[:5 * n, :5 * n] @ power
        growth = max(growth, float(np.sqrt(np.linalg.norm(power, 1) * np.linalg.norm(power, np.inf))))  # ≥ ‖·‖₂
    return np.array(states), growth, float(np.linalg.norm(M * h, 1))


@pytest.mark.slow  # dense 520 × 520 exponentials and powers for the reference: ≈ 10–60 s
@pytest.mark.parametrize("duration, record", [(10.0, 10.0), (5.0, 0.5)])
def test_chebyshev_propagation_matches_a_dense_exponential(monkeypatch, duration, record):
    """100 followers (the smallest ideal fleet that is propagated exactly) through the Chebyshev
    path: one 10 s step (the 10⁴ benchmark's regime), or ten of 0.5 s, against ``expm`` of the whole
    520 × 520 lifted matrix."""
    n = 100
    top, d = _ring(n)
    monkeypatch.setattr(integrate, "MODAL_LIMIT", 0)
    rng = np.random.default_rng(3)
    p0 = np.c_[rng.uniform(0.0, 10.0, (n, 3)), np.zeros(n), rng.uniform(-0.5, 0.5, n)]
    s = VerifySettings(model="linear", duration=duration, record_dt=record, disturbance=TERMS)
    steps = round(duration / record)
    for tr in simulate_runs(top, d.analysis.graphs, d.synthesis.gains, RUNS, settings=s, initial=InitialState(p0)):
        assert tr.integration.plan.method == "exact"
        M = _lifted(d.synthesis.gains, tr.law, n, s.leader.start, s.leader.velocity)
        ref, growth, norm_Mh = _reference(M, p0, record, steps)
        got = np.concatenate([tr.p, tr.v] + ([tr.x_hat.transpose(0, 3, 1, 2).reshape(-1, 3 * n, 5)]
                                             if tr.law == "deso" else []), axis=1)
        ref = ref[:, :got.shape[1]]
        # The method's bound per step is Σ_a (TOL S_a + NOISE max S) ‖Z_a‖ over the terms it sums:
        # the state's flow and each input coefficient's response, which over a step h is at most
        # about ‖L_s‖ λ_max h times the coefficient (the observer's gain on the sensed sum); a step's
        # error then travels with the flow (≤ growth). The reference's own error: expm is backward
        # stable to about ‖M h‖₁ ε per step (factor 100 for the bound's constants).
        scale = np.linalg.norm(ref, axis=(1, 2)).max()
        terms = max(1.0, np.linalg.norm(d.synthesis.gains.L_s) * np.linalg.eigvalsh(_ring_H(n))[-1] * record)
        k = np.arange(steps + 1)
        tol = k * (growth * (chebyshev.TOL + chebyshev.NOISE) * terms + 100 * norm_Mh * EPS) * scale
        assert np.all(np.linalg.norm(got - ref, axis=(1, 2)) <= tol)
        # and the target, far inside that bound
        assert np.linalg.norm(got[-1] - ref[-1]) <= 1e-8 * np.linalg.norm(ref[-1])


def test_chebyshev_agrees_with_the_modal_path_on_a_sparse_fleet(monkeypatch):
    """300 followers (H sparse): the series in H against eigh of H, two methods sharing no step."""
    top, d = _ring(300)
    s = replace(VerifySettings(model="linear", duration=4.0, record_dt=1.0, disturbance=TERMS))
    modal = simulate_runs(top, d.analysis.graphs, d.synthesis.gains, RUNS, settings=s)
    monkeypatch.setattr(integrate, "MODAL_LIMIT", 0)
    series = simulate_runs(top, d.analysis.graphs, d.synthesis.gains, RUNS, settings=s)
    for a, c in zip(modal, series):
        assert a.integration.plan.method == c.integration.plan.method == "exact"
        for key in ("p", "v") + (("x_hat",) if a.law == "deso" else ()):
            x, y = getattr(a, key), getattr(c, key)
            assert np.linalg.norm(x[-1] - y[-1]) <= 1e-8 * np.linalg.norm(x[-1])


def test_fit_meets_its_bound_on_a_known_function():
    """The series of a stiff 2 × 2 flow ``exp(h (A + λ G))`` on [0, g] is within its stated bound
    ``τ_a`` of it, row by row, at 10⁴ points (each exponential by SciPy)."""
    A, G = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [-300.0, -40.0]])
    g, h = 5.0, 2.0
    c = chebyshev.fit(lambda lam: np.array([sl.expm(h * (A + x * G)) for x in lam]), g)
    assert c is not None
    lam = np.linspace(0.0, g, 10_001)
    x = 2 * lam / g - 1
    T = np.cos(np.arange(c.shape[0])[:, None] * np.arccos(x))  # T_j(x)
    approx = np.einsum("jl,jab->lab", T, c)
    exact = np.array([sl.expm(h * (A + v * G)) for v in lam])
    S = np.linalg.norm(c, axis=2).max(axis=0)
    tau = chebyshev.TOL * S + chebyshev.NOISE * S.max()
    assert np.all(np.linalg.norm(approx - exact, axis=2).max(axis=0) <= tau)
