"""Actuator limits: the REMUS 100 derivation, saturation and lag of τ, the DESO's input (windup)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import DATA
from uuvsynth.actuators import Remus100Actuators, resolve
from uuvsynth.certificate import design
from uuvsynth.config import load_topology
from uuvsynth.models import VehicleParameters
from uuvsynth.scenario import ActuatorSettings, DisturbanceTerm
from uuvsynth.simulation import disturbance_for
from uuvsynth.verification import verify


def test_remus100_limits_follow_from_the_cited_data():
    """Each limit recomputed from Fossen's remus100.py data as the README derives it."""
    a = Remus100Actuators()
    q = 0.5 * 1026.0 * 1.5**2  # dynamic pressure at the reference speed (Pa)
    delta = math.radians(15.0)
    Y, Z = q * 2 * 0.00665 * 0.5 * delta, q * 2 * 0.00665 * 0.7 * delta
    n = 1525 / 60
    X = 0.9 * 1026 * 0.14**4 * (0.4566 * n**2 + (0.1798 - 0.4566) / 0.6632 * (0.944 * 1.5 / 0.14) * n)
    np.testing.assert_allclose(a.limits(), [X, Y, Z, 0.8 * Z, 0.8 * Y], rtol=1e-12)
    assert a.time_constants() == (1.0, 0.1, 0.1, 0.1, 0.1)


def test_remus100_scaling_laws():
    slow, fast = Remus100Actuators(speed=0.75), Remus100Actuators(speed=1.5)
    assert fast.fin_force(0.5) == pytest.approx(4 * slow.fin_force(0.5), rel=1e-12)  # lift ∝ U²
    bollard = Remus100Actuators(speed=0.0).thrust()  # J_a = 0: K_T = K_T0
    assert bollard == pytest.approx(0.9 * 1026 * 0.14**4 * 0.4566 * (1525 / 60) ** 2, rel=1e-12)
    assert fast.thrust() < bollard  # thrust falls with the advance number


def test_preset_bounds_the_linear_model_by_the_same_forces():
    p = VehicleParameters()
    act = resolve(ActuatorSettings(preset="remus100"), p)
    np.testing.assert_allclose(act.accel_limit * p.M_diag, act.limits, rtol=1e-12)
    own = resolve(ActuatorSettings(preset="remus100", accel_limit=(1.0,) * 5), p)
    np.testing.assert_array_equal(own.accel_limit, 1.0)
    assert not resolve(ActuatorSettings()).limited


@pytest.fixture(scope="module")
def short():
    top = load_topology(DATA / "short_fixed.yaml")
    return top, design(top).synthesis.gains


LIMITS = (40.0, 30.0, 30.0, 3.0, 2.0)


@pytest.mark.parametrize("lag", [None, (0.5, 0.1, 0.1, 0.1, 0.1)])
def test_applied_force_never_exceeds_its_limit(short, lag):
    top, gains = short
    s = replace(top.verify, model="nonlinear", baseline=False, duration=4.0,
                actuators=ActuatorSettings(limits=LIMITS, time_constant=lag))
    v = verify(top, gains, s, record=True)
    tr = v.trajectories[0]
    assert np.all(np.abs(tr.tau_applied) <= np.array(LIMITS) * (1 + 1e-12))
    assert np.any(np.abs(tr.tau) > LIMITS)  # the demand does go beyond: the limits are exercised
    assert v.models[0].deso.saturation_fraction > 0
    np.testing.assert_array_equal(np.abs(tr.tau_applied).max(axis=1), tr.series.tau_applied)
    if lag is None:
        np.testing.assert_allclose(tr.tau_applied, np.clip(tr.tau, -np.array(LIMITS), LIMITS), rtol=0, atol=1e-9)
    else:
        assert np.all(tr.tau_applied[0] == 0)  # the lag starts from idle actuators


def test_first_order_lag_follows_its_input(short):
    """τ̇_applied = (clip(τ) − τ_applied)/T: check the derivative at the records by finite differences."""
    top, gains = short
    T = np.array([0.5, 0.2, 0.2, 0.1, 0.1])
    s = replace(top.verify, model="nonlinear", baseline=False, duration=2.0, dt=1e-3, record_dt=1e-3,
                integrator="rk4", actuators=ActuatorSettings(limits=(1e6,) * 5, time_constant=tuple(T)))
    tr = verify(top, gains, s, record=True).trajectories[0]
    rate = np.gradient(tr.tau_applied, tr.t, axis=0)[1:-1]
    expected = ((tr.tau - tr.tau_applied) / T)[1:-1]
    scale = np.abs(expected).max()
    np.testing.assert_allclose(rate, expected, atol=2e-2 * scale)


def test_applied_input_keeps_the_disturbance_estimate_honest(short):
    """Saturated for good by a disturbance beyond the actuators' reach: the DESO that integrates
    the applied input still estimates the true disturbance; the one fed the commanded input
    mistakes the saturation deficit for a disturbance (windup)."""
    top, gains = short
    d_true = (0.5, 0.0, 0.0, 0.0, 0.0)
    base = replace(top.verify, model="linear", baseline=False, duration=10.0,
                   disturbance=(DisturbanceTerm("constant", d_true),))
    applied = replace(base, actuators=ActuatorSettings(accel_limit=(0.3,) * 5))
    commanded = replace(base, actuators=ActuatorSettings(accel_limit=(0.3,) * 5, deso_input="commanded"))
    final = slice(-100, None)  # the last second
    tr_a = verify(top, gains, applied, record=True).trajectories[0]
    tr_c = verify(top, gains, commanded, record=True).trajectories[0]
    truth = disturbance_for(base, top.n_followers).value(0.0, 0.0)
    # applied: d (what the DESO must estimate) is the real disturbance, and d̂ has converged to it
    np.testing.assert_allclose(tr_a.d, np.broadcast_to(truth, tr_a.d.shape), atol=1e-9)
    assert np.abs(tr_a.x_hat[final, :, 0, 2] - truth[:, 0]).max() < 1e-2
    # commanded: d̂ absorbs the deficit u − sat(u) and drifts away from the real disturbance
    assert np.abs(tr_c.x_hat[final, :, 0, 2] - truth[:, 0]).max() > 0.1
    assert np.all(tr_a.series.saturated[final]) and np.all(tr_c.series.saturated[final])
