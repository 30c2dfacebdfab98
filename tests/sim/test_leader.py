"""The leader is the one place that knows how it moves: its p, v and a agree with each other, and
no other module of the simulator reads its constant velocity."""

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from uuvsynth.io.config import load_topology
from uuvsynth.io.scenario import LeaderSettings, SensingSettings
from uuvsynth.sim import leader as leader_module
from uuvsynth.sim.leader import Leader
from uuvsynth.sim.simulation import Run, simulate_runs
from uuvsynth.study.design import design

from helpers import CONFIGS


def test_velocity_and_acceleration_are_the_derivatives_of_the_output():
    """Central differences of p (and v) match v (and a); a ramp has no truncation error, so the only
    error is the rounding of p at |p| ≈ 10 m over a step of 1e-3 s."""
    leader = Leader.of(LeaderSettings(start=(1.0, -2.0, 3.0, 0.1, 0.2), velocity=(0.5, 0.3, -0.05, 0.01, 0.02)))
    t, h = np.linspace(0.0, 20.0, 41)[:, None], 1e-3
    tol = 10 * np.finfo(float).eps * 20 / h
    assert leader.p(t).shape == leader.v(t).shape == leader.a(t).shape == (41, 5)
    assert np.allclose((leader.p(t + h) - leader.p(t - h)) / (2 * h), leader.v(t), rtol=0, atol=tol)
    assert np.allclose((leader.v(t + h) - leader.v(t - h)) / (2 * h), leader.a(t), rtol=0, atol=tol)
    for k, tk in enumerate(t[:, 0]):  # a scalar time gives the row of the array call
        assert np.array_equal(leader.p(tk), leader.p(t)[k]) and np.array_equal(leader.v(tk), leader.v(t)[k])


def test_only_the_leader_and_exact_propagation_read_its_velocity(monkeypatch):
    """A manoeuvring leader is a change of Leader (and of ExactLinear's ramp exosystem) alone: every read
    of the leader's constant velocity, recorded with the module it comes from while both models fly the
    paper's set by RK4 and on a sampled network exactly, is from those two."""
    readers = set()
    read = Leader.__getattribute__

    def spy(self, name):
        if name == "velocity":
            readers.add(Path(sys._getframe(1).f_code.co_filename).name)
        return read(self, name)

    monkeypatch.setattr(leader_module.Leader, "__getattribute__", spy)
    top = load_topology(CONFIGS / "paper_switching.yaml")
    d = design(top)
    short = replace(top.verify, duration=0.2)
    simulate_runs(top, d.analysis.graphs, d.gains, [Run("linear", "deso"), Run("nonlinear", "baseline")],
                  settings=short, record=False)
    sampled = replace(short, sensing=SensingSettings(rate=10.0, latency=0.1))
    simulate_runs(top, d.analysis.graphs, d.gains, [Run("linear", "deso")], settings=sampled, record=False)
    assert readers == {"leader.py", "integrate.py"}
