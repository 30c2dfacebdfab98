"""The batched span (sim/segments.py) against the step-by-step walk: the same run, bit for bit.

Batching evaluates the right-hand side, the limit checks and the records of a whole span with a
leading time axis; elementwise arithmetic is the same with or without that axis, so the two
independent walks must give identical trajectories, including where an input limit binds (the
batch is then re-done step by step, with RK4 where it binds) and where long spans are cut.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uuvsynth.graph.topology import topology_graphs
from uuvsynth.io.config import load_topology
from uuvsynth.io.scenario import ActuatorSettings, StartSettings
from uuvsynth.lmi.channel import Gains
from uuvsynth.sim import segments
from uuvsynth.sim.simulation import Run, simulate_runs

from helpers import DATA

REALISTIC = DATA.parent.parent / "configs" / "paper_switching_realistic.yaml"
RUNS = (Run("linear", "deso"), Run("linear", "baseline"))
FIELDS = ("p", "v", "d", "u", "x_hat")
SERIES = ("e_p", "e_v", "u_norm", "saturated", "min_distance")


@pytest.fixture(scope="module")
def realistic():
    """The realistic network with gains its network certificate accepts (as in the benchmark)."""
    from uuvsynth import analyze

    top = load_topology(REALISTIC)
    lam = analyze(top).lambda0
    K = np.array([-0.25, -1.0]) / lam
    gains = Gains(np.array([0.6, 0.12, 0.008]) / lam, K, K)
    return top, topology_graphs(top), gains, replace(top.verify, model="linear", duration=3.0)


def _both(case, monkeypatch, **kw):
    top, graphs, gains, base = case
    s = replace(base, **kw)
    batched = simulate_runs(top, graphs, gains, RUNS, settings=s, record=True)
    with monkeypatch.context() as m:
        m.setattr(segments.Walker, "batched", lambda self, *a: False)
        stepwise = simulate_runs(top, graphs, gains, RUNS, settings=s, record=True)
    return batched, stepwise


def _assert_identical(a, b):
    for x, y in zip(a, b):
        assert x.integration == y.integration
        for key in FIELDS:
            np.testing.assert_array_equal(getattr(x, key), getattr(y, key), err_msg=key)
        for key in SERIES:
            np.testing.assert_array_equal(getattr(x.series, key), getattr(y.series, key), err_msg=key)


@pytest.mark.parametrize("actuators", ["none", "binding"])
def test_batched_spans_equal_the_step_by_step_walk(realistic, monkeypatch, actuators):
    kw = {} if actuators == "none" else {"actuators": ActuatorSettings(accel_limit=(4.0,) * 5),
                                         "start": StartSettings(spread=3.0, yaw=0.05)}
    batched, stepwise = _both(realistic, monkeypatch, **kw)
    assert batched[0].integration.plan.method == "exact"
    if actuators == "binding":  # the limit does bind somewhere, so some spans fall back
        assert batched[0].series.saturated.any() and not batched[0].series.saturated.all()
    _assert_identical(batched, stepwise)


def test_cut_spans_equal_whole_ones(realistic, monkeypatch):
    """Spans longer than the batch budget are cut (records at the cuts taken once)."""
    whole, _ = _both(realistic, monkeypatch)
    monkeypatch.setattr(segments, "BATCH_VALUES", 1)  # two instants per batch
    cut, stepwise = _both(realistic, monkeypatch)
    _assert_identical(cut, whole)
    _assert_identical(cut, stepwise)


def test_an_ideal_network_batches_its_graph_products(realistic, monkeypatch):
    """No network events: spans run from switch to switch, and the batch applies H to every instant."""
    from uuvsynth.io.scenario import CommsSettings, SensingSettings
    from uuvsynth.sim import simulation

    monkeypatch.setattr(simulation, "LARGE_FLEET", 1)  # a small ideal fleet, propagated exactly
    batched, stepwise = _both(realistic, monkeypatch, sensing=SensingSettings(), comms=CommsSettings(),
                              actuators=ActuatorSettings())
    assert batched[0].integration.plan.method == "exact"
    _assert_identical(batched, stepwise)
