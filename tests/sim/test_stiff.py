"""Stiff certified loops (issue 15, item 3): a ring of 100 with one pin, gains near 10⁴.

The certificate proves the loop stable; RK4 at the grid step is not (|dt μ| ≈ 28). ``verify`` must
integrate it, and may call a breakdown the plant's (exit 4) only when the plant broke down.
The reference here is written from SPEC A4/A5 directly: the lifted per-channel matrix of the
double-integrator fleet under (55)–(57) (and (101)), the leader's ramp and the disturbance (98)
carried by an exosystem, propagated with ``scipy.linalg.expm`` — no uuvsynth code.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sl

from uuvsynth.errors import IntegrationError
from uuvsynth.io.config import load_topology
from uuvsynth.io.scenario import VerifySettings
from uuvsynth.sim.simulation import InitialState
from uuvsynth.study.design import design
from uuvsynth.study.verification import verify

from helpers import DATA

RING = DATA / "ring100_one_pin.yaml"
N, T, REC = 100, 5.0, 0.01  # followers, duration (s), record interval (s)
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def ring():
    top = load_topology(RING)
    d = design(top)
    assert d.certificate.certified
    return top, d.synthesis.gains


def _ring_H() -> np.ndarray:
    """H = L + B of a ring of N with b_1 = 1, from its definition."""
    A = np.zeros((N, N))
    k = np.arange(N)
    A[k, (k + 1) % N] = A[(k + 1) % N, k] = 1.0
    return np.diag(A.sum(axis=1)) - A + np.diag(np.r_[1.0, np.zeros(N - 1)])


def _reference(gains, p0: np.ndarray, law: str, leader_start, leader_velocity):
    """Exact records of (e_p, e_v, e_d) every REC s, per SPEC A5 and B4, channel by channel."""
    H = _ring_H()
    b = H.sum(axis=1)  # row sums of L vanish: what is left is the pinning b_i
    l1, l2, l3 = gains.L_s
    k1, k2 = gains.K_s if law == "deso" else gains.baseline_K_s
    s = 1.0 + 0.25 * np.arange(N)
    c1 = np.array([0.20, 0.15, 0.10, 0.02, 0.02])
    amp = 0.05 * np.array([1.0, 1.0, 1.0, 0.2, 0.2])
    I, Z = np.eye(N), np.zeros((N, N))
    # Per channel the state is [p, v, p̂, v̂, d̂] (each N); channel c's inputs are driven by its own
    # copy of the exosystem w = [1, t, sin 0.5t, cos 0.5t], so one exponential serves all five:
    # column c of the propagated array holds channel c's state and only its own copy of w.
    W = np.zeros((4, 4))
    W[1, 0], W[2, 3], W[3, 2] = 1.0, 0.5, -0.5
    n5, nz = 5 * N, 5 * N + 20
    # u = k1 (H p̂ − b p0) + k2 (H v̂ − b v0) − d̂ (57), or k1 (H p − b p0) + k2 (H v − b v0) (101);
    # p0 = start + vel·t, v0 = vel: u's exogenous part is −k1 b (start + vel t) − k2 b vel.
    u_x = np.block([[Z, Z, k1 * H, k2 * H, -I]]) if law == "deso" else np.block([[k1 * H, k2 * H, Z, Z, Z]])
    zeta = np.block([[-H, Z, H, Z, Z]])  # (56): H (p̂ − p)
    M = np.zeros((nz, nz))
    M[0:N, N:2 * N] = I  # ṗ = v
    M[N:2 * N, :n5] = u_x  # v̇ = u + d (49)
    if law == "deso":  # (55): x̂̇ = A x̂ + B u − L ζ
        M[2 * N:3 * N, :n5] = -l1 * zeta
        M[2 * N:3 * N, 3 * N:4 * N] += I
        M[3 * N:4 * N, :n5] = u_x - l2 * zeta
        M[3 * N:4 * N, 4 * N:5 * N] += I
        M[4 * N:5 * N, :n5] = -l3 * zeta
    z = np.zeros((nz, 5))
    for c in range(5):
        u_w = np.stack([-k1 * b * leader_start[c] - k2 * b * leader_velocity[c], -k1 * b * leader_velocity[c],
                        np.zeros(N), np.zeros(N)], axis=1)
        d_w = np.stack([s * c1[c], np.zeros(N), np.full(N, amp[c]), np.zeros(N)], axis=1)  # (98) before 15 s
        w = slice(n5 + 4 * c, n5 + 4 * c + 4)
        M[N:2 * N, w] = u_w + d_w
        if law == "deso":
            M[3 * N:4 * N, w] = u_w
        M[w, w] = W
        z[:N, c] = z[2 * N:3 * N, c] = p0[:, c]
        z[w, c] = [1.0, 0.0, 0.0, 1.0]
    Phi = sl.expm(M * REC)
    steps = round(T / REC)
    out = np.zeros((3, steps + 1, N, 5))  # p − p0, v − v0, d − d̂ per channel
    start, vel = np.asarray(leader_start), np.asarray(leader_velocity)
    for j in range(steps + 1):
        t = j * REC
        d = s[:, None] * c1 + amp * np.sin(0.5 * t)
        out[:, j] = [z[:N] - start - vel * t, z[N:2 * N] - vel, d - z[4 * N:5 * N] if law == "deso" else 0 * d]
        z = Phi @ z
    norms = np.linalg.norm(out, axis=3).max(axis=2)  # max_i ‖·‖ over the 5 channels
    return norms, np.linalg.norm(M[:n5, :n5] * REC, 1), steps


@pytest.mark.slow  # two dense 520 × 520 exponentials for the reference: ≈ 5–10 s
def test_stiff_ring_verifies_and_matches_an_exact_reference(ring):
    top, gains = ring
    rng = np.random.default_rng(7)
    p0 = np.zeros((N, 5))
    p0[:, :3] = rng.uniform(0.0, 10.0, size=(N, 3))
    p0[:, 4] = rng.uniform(-0.5, 0.5, size=N)
    s = VerifySettings(model="linear", duration=T, record_dt=REC)
    v = verify(top, gains, s, initial=InitialState(p0))  # exit 4 before: "the closed loop diverged" at 0.08 s
    assert v.trajectories[0].integration.plan.method == "exact"
    for tr in v.trajectories:
        ref, norm_Mh, steps = _reference(gains, p0, tr.law, s.leader.start, s.leader.velocity)
        # Both sides are exact up to rounding. expm of M h is backward stable with a relative error
        # of about ‖M h‖₁ ε per step (the scaling-and-squaring bound); 500 steps of a stable
        # propagation add up at most linearly. Errors are differences of states of size up to
        # max|state| — bounded here by the largest measure recorded — hence the allowance below,
        # with a factor 100 for the constants of the bounds.
        scale = max(1.0, float(np.max(ref)))
        tol = 100 * steps * norm_Mh * EPS * scale
        sr = tr.series
        got = [sr.e_p, sr.e_v] + ([sr.e_d] if tr.law == "deso" else [])
        for g, r in zip(got, ref):
            np.testing.assert_allclose(g, r, rtol=0, atol=tol)
    m = v.models[0]
    assert np.isfinite(m.deso.e_p) and m.deso.e_d < 0.1  # the DESO tracks (98) on this loop too


@pytest.mark.slow
def test_stiff_ring_nonlinear_does_not_falsely_diverge(ring):
    """The 5-DOF vehicle has no exact propagation: RK4 sub-steps the grid to |h μ| ≤ 2. With a
    matched plant the linearised vehicle is (49) exactly, so it must agree with the exact linear run."""
    top, gains = ring
    s = VerifySettings(model="linear", duration=0.2, record_dt=0.05, baseline=False)
    lin = verify(top, gains, s)
    non = verify(top, gains, replace(s, model="nonlinear"))
    plan = non.trajectories[0].integration.plan
    assert plan.method == "auto" and plan.divisions > 1 and plan.stiffness <= 2.0 + 1e-12
    # Over 0.2 s the slow modes (|λ| ≲ 10 1/s) carry RK4's global error ~ T (h|λ|)⁴ |λ| ≪ 1e-9 and
    # the fast ones are damped by both methods to below rounding; the angles enter through J(η)
    # only, to rounding with a matched plant. 1e-6 of the error's size leaves room for the
    # transient's rounding at gains 1e4.
    a, b = lin.trajectories[0].series.e_p, non.trajectories[0].series.e_p
    np.testing.assert_allclose(b, a, rtol=1e-6)


def test_stiff_explicit_beyond_budget_or_unstable_is_exit_2(ring):
    top, gains = ring
    with pytest.raises(IntegrationError, match=r"rk4 at dt = 0\.001 s is unstable") as e:
        verify(top, gains, VerifySettings(model="linear", duration=0.1, integrator="rk4"))
    assert e.value.exit_code == 2
    with pytest.raises(IntegrationError, match=r"beyond the budget") as e:
        verify(top, gains, VerifySettings(model="nonlinear", duration=200.0))
    assert e.value.exit_code == 2


@pytest.mark.slow
def test_exact_propagation_agrees_with_rk4_through_switches_steps_sines_and_offsets():
    """Every input the exact stepper carries, on the paper's switching set: formation offsets, a
    disturbance step, two sines of different frequency and phase, follower-restricted terms. At
    dt = 25 ms (|dt μ| ≈ 4.8) auto is exact; RK4 at 1 ms is the reference, its own error estimated
    by Richardson extrapolation against RK4 at 2 ms (|x(h) − x(2h)| / 15 for a fourth-order method)."""
    from uuvsynth.io.scenario import DisturbanceTerm
    from uuvsynth.sim.simulation import Run, simulate_runs

    top = load_topology(DATA.parent.parent / "configs" / "paper_switching.yaml")
    top = replace(top, formation=tuple((1.0 * i, -2.0 * i, 0.5 * i, 0.0, 0.1 * i) for i in range(top.n_followers)))
    d = design(top)
    terms = (DisturbanceTerm("constant", (0.2, 0.1, -0.1, 0.02, 0.01)),
             DisturbanceTerm("step", (-0.3, 0.2, 0.1, -0.03, 0.02), time=1.0, followers=(1, 3)),
             DisturbanceTerm("sinusoid", (0.05, 0.05, 0.05, 0.01, 0.01), frequency=0.5),
             DisturbanceTerm("sinusoid", (0.1, -0.05, 0.02, 0.0, 0.01), frequency=3.0, phase=0.4))
    base = replace(top.verify, model="linear", duration=2.0, record_dt=0.05, disturbance=terms)
    runs = (Run("linear", "deso"), Run("linear", "baseline"))

    def sim(**kw):
        return simulate_runs(top, d.analysis.graphs, d.synthesis.gains, runs, settings=replace(base, **kw), record=True)

    exact = sim(dt=0.025)
    assert exact[0].integration.plan.method == "exact"
    fine, coarse = sim(dt=1e-3, integrator="rk4"), sim(dt=2e-3, integrator="rk4")
    for e, f, c in zip(exact, fine, coarse):
        for key in ("p", "v", "x_hat"):
            x, y, z = getattr(e, key), getattr(f, key), getattr(c, key)
            if e.law == "baseline" and key == "x_hat":
                continue
            richardson = np.abs(y - z) / 15  # RK4(1 ms)'s own error, per sample
            # 10× the estimate (it is asymptotic) plus rounding of states of this size
            np.testing.assert_array_less(np.abs(x - y), 10 * richardson + 1e-10 * max(1.0, np.abs(y).max()))
