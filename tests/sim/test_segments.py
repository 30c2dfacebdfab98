"""The batched span (sim/segments.py) against the step-by-step walk: the same run, to rounding.

Batching propagates a whole span from its start with the step maps of every instant stacked
(``ExactLinear.advance_span``) and evaluates the right-hand side, the limit checks and the records
with a leading time axis; the step-by-step walk composes one step map per instant. Both evaluate
the same exact transition, so the two independent walks must give the same trajectories up to the
rounding of those products, including where an input limit binds (the batch is then re-done step by
step, with RK4 where it binds) and where long spans are cut.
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


def _assert_same(a, b):
    """Equal to the rounding of exact propagation: a record composes at most ``HORIZONS`` step maps
    (norms O(1) on this stable loop) differently in the two walks, 8 ε each, and a record inherits the
    differences of every earlier span (the loop contracts them; summed here without that credit)."""
    from uuvsynth.sim.integrate import HORIZONS

    eps = np.finfo(float).eps
    for x, y in zip(a, b):
        assert x.integration == y.integration
        spans = x.t.size  # at most one span per record instant
        for key in FIELDS:
            u, w = getattr(x, key), getattr(y, key)
            if w is None:  # (101) has no estimates
                assert u is None, key
                continue
            scale = np.nanmax(np.abs(w))
            np.testing.assert_allclose(u, w, rtol=0, atol=8 * HORIZONS * spans * eps * scale, err_msg=key)
        for key in SERIES:
            u, w = getattr(x.series, key), getattr(y.series, key)
            if u.dtype == bool:  # a limit decision flips only within rounding of the limit: never here
                np.testing.assert_array_equal(u, w, err_msg=key)
            else:
                np.testing.assert_allclose(u, w, rtol=0, atol=8 * HORIZONS * spans * eps * np.nanmax(np.abs(w)),
                                           err_msg=key)


@pytest.mark.parametrize("actuators", ["none", "preset", "binding"])
def test_batched_spans_equal_the_step_by_step_walk(realistic, monkeypatch, actuators):
    """Without limits the records' right-hand side is evaluated later, many spans at once; with the
    config's preset (checked, not binding) and with a binding limit it is evaluated per span."""
    kw = {"none": {"actuators": ActuatorSettings()}, "preset": {},
          "binding": {"actuators": ActuatorSettings(accel_limit=(4.0,) * 5),
                      "start": StartSettings(spread=3.0, yaw=0.05)}}[actuators]
    batched, stepwise = _both(realistic, monkeypatch, **kw)
    assert batched[0].integration.plan.method == "exact"
    if actuators == "binding":  # the limit does bind somewhere, so some spans fall back
        assert batched[0].series.saturated.any() and not batched[0].series.saturated.all()
    _assert_same(batched, stepwise)


def test_cut_spans_equal_whole_ones(realistic, monkeypatch):
    """Spans longer than the batch budget are cut (records at the cuts taken once)."""
    whole, _ = _both(realistic, monkeypatch)
    monkeypatch.setattr(segments, "BATCH_VALUES", 1)  # two instants per batch
    cut, stepwise = _both(realistic, monkeypatch)
    _assert_same(cut, whole)
    _assert_same(cut, stepwise)


def test_an_ideal_network_batches_its_graph_products(realistic, monkeypatch):
    """No network events: spans run from switch to switch, and the batch applies H to every instant."""
    from uuvsynth.io.scenario import CommsSettings, SensingSettings
    from uuvsynth.sim import integrate

    monkeypatch.setattr(integrate, "LARGE_FLEET", 1)  # a small ideal fleet, propagated exactly
    batched, stepwise = _both(realistic, monkeypatch, sensing=SensingSettings(), comms=CommsSettings(),
                              actuators=ActuatorSettings())
    assert batched[0].integration.plan.method == "exact"
    _assert_same(batched, stepwise)


@pytest.mark.parametrize("ideal", ["sensing", "comms"])
def test_one_ideal_channel_batches_its_records(realistic, monkeypatch, ideal):
    """One channel held, the other exact: the records of many spans (several modes, held inputs of
    one pattern) are evaluated together, and agree with the walk that evaluates each instant alone."""
    from uuvsynth.io.scenario import CommsSettings, SensingSettings

    kw = {"sensing": SensingSettings()} if ideal == "sensing" else {"comms": CommsSettings()}
    batched, stepwise = _both(realistic, monkeypatch, actuators=ActuatorSettings(), **kw)
    assert batched[0].integration.plan.method == "exact"
    assert np.unique(batched[0].mode).size > 1  # the records of one write span several modes
    _assert_same(batched, stepwise)


@pytest.mark.parametrize("network", ["realistic", "ideal"])
def test_records_evaluated_together_equal_each_span_alone(realistic, monkeypatch, network):
    """The recorder evaluates the right-hand side of many spans' records at once (a Segment.stack:
    each instant under its own mode, step terms and held inputs); elementwise, so the same numbers
    bit for bit as evaluating each span under its own segment."""
    from uuvsynth.io.scenario import CommsSettings, SensingSettings
    from uuvsynth.sim import integrate, records
    from uuvsynth.sim.closedloop import Segment

    top, graphs, gains, base = realistic
    kw = {"actuators": ActuatorSettings()}
    if network == "ideal":
        monkeypatch.setattr(integrate, "LARGE_FLEET", 1)
        kw.update(sensing=SensingSettings(), comms=CommsSettings())
    seen, add = [], records.Recorder.add

    def spy(self, j, t, X, ex=None, seg=None):
        if seg is not None:
            seen.append((self.loop, t, X.copy(), seg))
        add(self, j, t, X, ex, seg)

    monkeypatch.setattr(records.Recorder, "add", spy)
    simulate_runs(top, graphs, gains, RUNS, settings=replace(base, **kw), record=True)
    loop = seen[0][0]
    assert len({s.mode for *_, s in seen}) > 1  # several spans, under several modes
    t, X = np.concatenate([e[1] for e in seen]), np.concatenate([e[2] for e in seen])
    together = loop.extras(t[:, None, None], X, Segment.stack([e[3] for e in seen], [e[1].size for e in seen]))
    alone = [loop.extras(ti[:, None, None], Xi, s) for _, ti, Xi, s in seen]
    for k, part in enumerate(together.parts):
        if part is None:
            assert all(a.parts[k] is None for a in alone)
            continue
        np.testing.assert_array_equal(part, np.concatenate([a.parts[k] for a in alone]))
