"""Fleet simulator: against the exact error dynamics (59)/(61), batching, schedules, inputs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla

from uuvsynth.errors import ConfigError
from uuvsynth.graph.topology import DENSE_LIMIT
from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.io.scenario import DisturbanceTerm, VerifySettings
from uuvsynth.lmi.channel import B_0s, controller_parts, error_operator, observer_parts
from uuvsynth.sim.simulation import (
    InitialState,
    Run,
    mode_signal,
    simulate,
    simulate_runs,
)
from uuvsynth.study.design import design
from uuvsynth.study.verification import run_metrics

from helpers import CONFIGS

CONST_D = (0.2, -0.15, 0.1, 0.02, -0.03)


def cascade_prediction(H, L_s, K_s, e0, eps0, t):
    """Exact solution of (59) and (61) for one channel with constant d (ḣ = 0), node-major."""
    n = H.shape[0]
    Gamma, Pi = np.array([[0.0, 0.0, 1.0]]), np.eye(2, 3)
    M_obs = error_operator(H, *observer_parts(L_s))
    M_ctl = error_operator(H, *controller_parts(K_s))
    G = error_operator(H, B_0s @ Gamma, -B_0s @ K_s[None, :] @ Pi)
    F = np.block([[M_obs, np.zeros((3 * n, 2 * n))], [G, M_ctl]])
    z = sla.expm(F * t) @ np.r_[e0, eps0]
    return z[: 3 * n].reshape(n, 3), z[3 * n:].reshape(n, 2)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["linear", "nonlinear"])
def test_simulation_follows_the_error_dynamics_59_61(model):
    top = load_topology(CONFIGS / "line6_formation.yaml")  # fixed, with formation offsets
    d = design(top)
    s = VerifySettings(duration=4.0, dt=1e-3, disturbance=(DisturbanceTerm("constant", CONST_D),))
    tr = simulate(top, d.analysis.graphs, d.synthesis.gains, model=model, settings=s)
    H = d.analysis.graphs[0].dense_H()
    r = np.array(top.formation)
    p_init = tr.p[0]
    for c in range(5):
        e0 = np.zeros((top.n_followers, 3))
        e0[:, 2] = CONST_D[c]  # p̂ = p, v̂ = v = 0, d̂ = 0
        eps0 = np.c_[p_init[:, c] - tr.p0[0, c] - r[:, c], np.full(top.n_followers, -tr.v0[0, c])]
        for k in (100, 250, 400):  # samples at 1, 2.5, 4 s
            e, eps = cascade_prediction(H, d.synthesis.L_s, d.synthesis.K_s, e0.ravel(), eps0.ravel(), tr.t[k])
            scale = np.abs(eps0).max() + abs(CONST_D[c]) + 1e-3
            np.testing.assert_allclose(tr.d[k, :, c] - tr.x_hat[k, :, c, 2], e[:, 2], atol=1e-7 * scale)
            np.testing.assert_allclose(tr.p[k, :, c] - tr.p0[k, c] - r[:, c], eps[:, 0], atol=1e-7 * scale)
            np.testing.assert_allclose(tr.v[k, :, c] - tr.v0[k, c], eps[:, 1], atol=1e-7 * scale)


@pytest.mark.slow
def test_linear_and_nonlinear_agree_with_a_matched_plant():
    """With a matched plant the linearised vehicle is (49) exactly. RK4 integrates (p, v) in one and
    (η, ν) in the other, so they agree to its truncation error, O(dt⁴): tolerance 1e-6."""
    top = load_topology(CONFIGS / "paper_switching.yaml")
    d = design(top)
    s = VerifySettings(duration=6.0, dt=2e-3, integrator="rk4")
    lin, non = simulate_runs(top, d.analysis.graphs, d.synthesis.gains,
                             (Run("linear", "deso"), Run("nonlinear", "deso")), settings=s)
    for name in ("p", "v", "d", "u"):
        np.testing.assert_allclose(getattr(non, name), getattr(lin, name), rtol=0, atol=1e-6)
    np.testing.assert_allclose(non.x_hat, lin.x_hat, rtol=0, atol=1e-6)
    assert non.tau is not None and lin.tau is None
    m_lin, m_non = run_metrics(lin), run_metrics(non)
    for key in ("e_p", "e_v", "e_d", "peak_u", "min_distance"):
        assert getattr(m_non, key) == pytest.approx(getattr(m_lin, key), rel=1e-6, abs=1e-9)


@pytest.mark.slow
def test_batched_runs_equal_separate_runs():
    top = load_topology(CONFIGS / "relay_switching.yaml")
    d = design(top)
    s = VerifySettings(duration=1.5, dt=1e-3)
    runs = (Run("nonlinear", "deso"), Run("linear", "baseline"))
    batched = simulate_runs(top, d.analysis.graphs, d.synthesis.gains, runs, settings=s)
    # The same arithmetic up to the BLAS's summation order: each step may round differently by eps
    # relative, and the stable loop carries at most the sum over the steps (×10 for transient growth).
    steps = round(s.duration / s.dt)
    for run, tr in zip(runs, batched):
        alone = simulate(top, d.analysis.graphs, d.synthesis.gains, model=run.model, law=run.law, settings=s)
        for x, y in ((tr.p, alone.p), (tr.u, alone.u)):
            assert np.abs(x - y).max() <= 10 * steps * np.finfo(float).eps * np.abs(y).max()


@pytest.mark.slow
def test_baseline_has_no_observer_and_keeps_an_offset():
    """(101) under a constant disturbance: steady state K_p H ε_p = −d, so ε_p = −H⁻¹ d / k_1."""
    top = load_topology(CONFIGS / "paper_fixed.yaml")
    d = design(top)
    s = VerifySettings(duration=25.0, dt=2e-3, disturbance=(DisturbanceTerm("constant", CONST_D),))
    tr = simulate(top, d.analysis.graphs, d.synthesis.gains, law="baseline", settings=s)
    assert tr.x_hat is None
    H = d.analysis.graphs[0].dense_H()
    expected = -np.linalg.solve(H, np.tile(CONST_D, (4, 1))) / d.synthesis.K_s[0]
    np.testing.assert_allclose(tr.p[-1] - tr.p0[-1], expected, rtol=1e-4, atol=1e-6)


def paper_profile(t: np.ndarray, n: int) -> np.ndarray:
    """d_i(t) of (98), written from SPEC B4: (samples, n, 5), the second constant from 15 s on."""
    t = np.asarray(t)[:, None, None]
    s = 1 + 0.25 * np.arange(n)[:, None]
    c = np.where(t < 15.0, np.array([0.20, 0.15, 0.10, 0.02, 0.02]), np.array([-0.10, 0.25, -0.15, -0.03, 0.03]))
    return s * c + 0.05 * np.sin(0.5 * t) * np.array([1, 1, 1, 0.2, 0.2])


def custom_profile(t: np.ndarray) -> np.ndarray:
    """The three terms of ``CUSTOM`` summed by hand, for followers 1 and 2: (samples, 2, 5)."""
    d = np.zeros((len(t), 2, 5))
    d[:, :, 0] = 1.0
    d[:, 1, 1] = np.asarray(t) >= 2.0
    d[:, :, 2] = np.sin(2.0 * np.asarray(t) + 0.5)[:, None]
    return d


CUSTOM = {
    "followers": 2, "edges": [[1, 2]], "leader": [1],
    "verify": {"disturbance": [
        {"type": "constant", "value": [1, 0, 0, 0, 0]},
        {"type": "step", "time": 2.0, "value": [0, 1, 0, 0, 0], "followers": [2]},
        {"type": "sinusoid", "value": [0, 0, 1, 0, 0], "frequency": 2.0, "phase": 0.5},
    ]},
}


@pytest.mark.parametrize("case", [pytest.param("paper", marks=pytest.mark.slow), "custom"])  # paper: 16 s of flight
def test_the_plant_feels_the_declared_disturbance(case):
    """The disturbance the simulated plant feels, ``d = η̈ − u`` as recorded (SPEC B4), is the declared
    profile at every record instant (steps on from their time, the last instant included) — the
    simulator's own disturbance path (constant and step parts per grid segment, sines inside each
    stage) against the profile written out here.

    Linear rows: ``η̈ = u + d`` is one addition, so ``(u + d) − u`` is d within eps·(|u| + |d|) and a
    few eps of the profile's own arithmetic: 8 eps. Nonlinear rows with a matched plant: τ_d = M J⁻¹ d
    passes the linearisation (48) and the plant, whose terms are at most as large as the largest input:
    64 eps of max |u|.
    """
    if case == "paper":
        top = load_topology(CONFIGS / "paper_fixed.yaml")
        s = VerifySettings(duration=16.0, dt=0.05, record_dt=0.25, disturbance="paper")  # the step at 15 s inside
    else:
        top = parse_topology(CUSTOM, "custom.yaml")
        s = replace(top.verify, duration=4.0, dt=0.05, record_dt=0.25)
    d = design(top)
    runs = (Run("linear", "deso"), Run("nonlinear", "deso"))
    eps = np.finfo(float).eps
    for tr in simulate_runs(top, d.analysis.graphs, d.synthesis.gains, runs, settings=s, record=True):
        ref = paper_profile(tr.t, top.n_followers) if case == "paper" else custom_profile(tr.t)
        assert tr.t[-1] == s.duration and np.any(tr.t == (15.0 if case == "paper" else 2.0))
        err = np.abs(tr.d - ref)
        if tr.model == "linear":
            assert np.all(err <= 8 * eps * (np.abs(tr.u) + np.abs(ref))), err.max()
        else:
            assert err.max() <= 64 * eps * np.abs(tr.u).max(), err.max()


def test_cyclic_and_random_mode_signals():
    top = load_topology(CONFIGS / "relay_switching.yaml")  # dwell [0.6, 0.6, 0.3]
    sig = mode_signal(top, 3000, 1e-3, seed=0)
    first = [top.modes[k].name for k in sig[[0, 599, 600, 1199, 1200, 1499, 1500]]]
    assert first == ["near", "near", "far", "far", "quiet", "quiet", "near"]
    rnd = replace(top, schedule=replace(top.schedule, order="random"))
    a, b, c = (mode_signal(rnd, 20000, 1e-3, seed) for seed in (1, 1, 2))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c) and set(np.unique(a)) <= {0, 1, 2}
    # Each run of one mode lasts a whole number of that entry's dwell.
    edges = np.flatnonzero(np.diff(a)) + 1
    lengths = np.diff(np.r_[0, edges])
    assert all(ln % 300 == 0 for ln in lengths)


def test_dwell_off_the_grid_is_rejected():
    top = load_topology(CONFIGS / "paper_switching.yaml")
    with pytest.raises(ConfigError, match=r"verify.dt: dwell of schedule entry 0 \(0.5 s\) is not a whole number"):
        mode_signal(top, 100, 0.3, seed=0)


def test_initial_state_is_the_default_scenario():
    init = InitialState.default(50, seed=3)
    assert np.all((init.p[:, :3] >= 0) & (init.p[:, :3] <= 10))
    assert np.all(init.p[:, 3] == 0) and np.all(np.abs(init.p[:, 4]) <= 0.5)
    np.testing.assert_array_equal(init.p, InitialState.default(50, seed=3).p)


@pytest.mark.slow
def test_a_thousand_vehicles_use_sparse_H():
    n = 1000
    doc = {"followers": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)], "leader": list(range(1, n + 1, 10))}
    top = parse_topology(doc, "ring1000.yaml")
    d = design(top)
    assert n > DENSE_LIMIT
    s = VerifySettings(duration=0.05, dt=0.01, disturbance="paper")
    lin, non = simulate_runs(top, d.analysis.graphs, d.synthesis.gains,
                             (Run("linear", "deso"), Run("nonlinear", "baseline")), settings=s)
    assert lin.p.shape == (6, n, 5) and np.all(np.isfinite(non.p))


@pytest.mark.slow
@pytest.mark.parametrize("model", ["linear", "nonlinear"])
def test_auto_step_agrees_with_fine_rk4(model):
    """The default step (from the closed-loop spectrum) against RK4 at dt = 2e-4 over the paper's
    switching scenario (3 s, both laws): metrics within 1e-3 relative (benchmarks/run.py checks the
    whole 20 s run against dt = 1e-4)."""
    top = load_topology(CONFIGS / "paper_switching.yaml")
    d = design(top)
    runs = (Run(model, "deso"), Run(model, "baseline"))
    base = replace(top.verify, duration=3.0, record_dt=1e-2)
    auto = simulate_runs(top, d.analysis.graphs, d.synthesis.gains, runs, settings=replace(base, integrator="auto"))
    fine = simulate_runs(top, d.analysis.graphs, d.synthesis.gains, runs,
                         settings=replace(base, integrator="rk4", dt=5e-4))
    for a, f in zip(auto, fine):
        ma, mf = run_metrics(a), run_metrics(f)
        for key in ("e_p", "e_v", "peak_u"):
            assert getattr(ma, key) == pytest.approx(getattr(mf, key), rel=1e-3), key
