"""The leader is the one place that knows how it moves: its p, v and a agree with each other, and
no other module of the simulator reads its constant velocity."""

import pathlib

import numpy as np

from uuvsynth.io.scenario import LeaderSettings
from uuvsynth.sim.leader import Leader

SIM = pathlib.Path(__file__).resolve().parents[2] / "uuvsynth" / "sim"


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


def test_only_the_leader_and_exact_propagation_read_its_velocity():
    """A manoeuvring leader is a change of Leader (and of ExactLinear's ramp exosystem) alone."""
    readers = sorted(p.name for p in SIM.glob("*.py") if "leader.velocity" in p.read_text())
    assert readers == ["integrate.py"]
