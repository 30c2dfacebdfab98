"""Exact propagation of the linear rows between network events (issue 14, items 3 and 6).

Between two events the double integrator with held network inputs is LTI; the exact stepper must
agree with RK4 at a small step to within RK4's own error. That error is estimated by Richardson
extrapolation: for a fourth-order method ``x(h) − x* ≈ (x(2h) − x(h)) / 15``. The events (samples,
deliveries, losses, switches) lie on the grid of every dt used, so all runs see the same inputs.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uuvsynth.graph.topology import topology_graphs
from uuvsynth.io.config import load_topology
from uuvsynth.io.scenario import ActuatorSettings, CommsSettings, SensingSettings
from uuvsynth.lmi.channel import Gains
from uuvsynth.sim.simulation import Run, simulate_runs

from helpers import DATA, run_once

REALISTIC = DATA.parent.parent / "configs" / "paper_switching_remus100.yaml"
RUNS = (Run("linear", "deso"), Run("linear", "baseline"))


@pytest.fixture(scope="module")
def realistic():
    """The realistic network with gains its network certificate accepts (poles −0.5 1/s, observer
    −0.2 1/s at λ0, as in the benchmark), no actuator limits."""
    from uuvsynth import analyze

    top = load_topology(REALISTIC)
    graphs = topology_graphs(top)
    lam = analyze(top).lambda0
    K = np.array([-0.25, -1.0]) / lam
    gains = Gains(np.array([0.6, 0.12, 0.008]) / lam, K, K)
    return top, graphs, gains, replace(top.verify, model="linear", duration=4.0, actuators=ActuatorSettings())


def _sim(case, **kw):
    top, graphs, gains, base = case
    return simulate_runs(top, graphs, gains, RUNS, settings=replace(base, **kw), record=True)


def _assert_close_to_rk4(exact, fine, coarse):
    """Exact within 4× RK4(fine)'s Richardson error plus rounding, and within 1e-8 (m, m/s)."""
    for e, f, c in zip(exact, fine, coarse):
        keys = ("p", "v") if e.law == "baseline" else ("p", "v", "x_hat")
        for key in keys:
            x, y, z = getattr(e, key), getattr(f, key), getattr(c, key)
            richardson = np.abs(y - z) / 15
            rounding = 1e-12 * max(1.0, np.abs(y).max())  # a few hundred steps of states of this size
            np.testing.assert_array_less(np.abs(x - y), 4 * richardson + rounding)
            assert np.abs(x - y).max() <= 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("network", ["sampled+delayed", "sampled+delayed+extrapolate", "comms only", "sensing only"])
def test_exact_agrees_with_rk4_on_an_impaired_network(realistic, network):
    comms = realistic[3].comms
    kw = {"sampled+delayed": {}, "sampled+delayed+extrapolate": {"comms": replace(comms, extrapolate=True)},
          "comms only": {"sensing": SensingSettings()}, "sensing only": {"comms": CommsSettings()}}[network]
    exact = _sim(realistic, **kw)
    assert exact[0].integration.plan.method == "exact"
    fine = _sim(realistic, integrator="rk4", dt=5e-4, **kw)
    coarse = _sim(realistic, integrator="rk4", dt=1e-3, **kw)
    _assert_close_to_rk4(exact, fine, coarse)


@pytest.mark.slow
def test_fallback_to_rk4_while_the_input_limit_binds(realistic, monkeypatch):
    """A start 3 m off its slot drives |u| past 4 m/s² (on and off, the held inputs jump); exact steps
    alone would ignore the clip. Where it binds the fallback takes today's RK4 steps, elsewhere exact
    ones, so it is as close to RK4 at a 8× smaller step as today's path (25 % slack for a binding
    inside an exact step, seen at neither end), while the clip's own effect is far larger."""
    from uuvsynth.io.scenario import StartSettings
    from uuvsynth.sim import integrate

    kw = {"start": StartSettings(spread=3.0, yaw=0.05), "duration": 6.0}
    limit = ActuatorSettings(accel_limit=(4.0,) * 5)
    clipped = _sim(realistic, actuators=limit, **kw)
    assert clipped[0].integration.plan.method == "exact" and clipped[0].series.saturated.any()
    fine = _sim(realistic, actuators=limit, integrator="rk4", dt=2.5e-4, **kw)
    free = _sim(realistic, **kw)
    monkeypatch.setattr(integrate, "exact_preferred", lambda *a: None)  # RK4 on every row (auto's step)
    today = _sim(realistic, actuators=limit, **kw)
    assert today[0].integration.plan.method == "auto"
    for c, f, u, t in zip(clipped, fine, free, today):
        err = np.abs(c.p - f.p).max()
        assert err <= 1.25 * np.abs(t.p - f.p).max()
        assert np.abs(u.p - f.p).max() > 100 * err


@pytest.mark.slow
def test_batched_seeds_equal_one_by_one(realistic):
    from uuvsynth.study.montecarlo import monte_carlo

    top, _, gains, base = realistic
    mc = monte_carlo(top, gains, base, runs=4)
    for o in mc.outcomes:
        alone = run_once(top, gains, base, o.seed)
        # the same arithmetic per row; BLAS may block a stacked product differently: rounding only
        for key in ("e_p", "e_v", "e_d"):
            assert getattr(o, key) == pytest.approx(getattr(alone, key), rel=1e-12, abs=1e-15)
        assert o.passed == alone.passed


def test_the_paper_idealised_scenario_keeps_its_integrator():
    """Its published metrics come from RK4 (auto): a small fleet on an ideal network is not switched
    to exact propagation (docs/exact-propagation.md), so `verify` reproduces them bit for bit."""
    from uuvsynth.study.design import design

    top = load_topology(DATA.parent.parent / "configs" / "paper_switching.yaml")
    d = design(top)
    s = replace(top.verify, duration=0.5)
    for tr in simulate_runs(top, d.analysis.graphs, d.synthesis.gains, RUNS, settings=s, record=False):
        assert tr.integration.plan.method == "auto"
