"""Actuator limits: the REMUS 100 and BlueROV2 Heavy derivations, saturation and lag of τ, the DESO's input."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.signal import step

from uuvsynth.io.config import load_topology
from uuvsynth.io.scenario import ACTUATOR_PRESETS, ActuatorSettings, DisturbanceTerm
from uuvsynth.sim.actuators import PRESETS, BlueROV2HeavyActuators, Remus100Actuators, resolve
from uuvsynth.sim.models import VehicleParameters
from uuvsynth.study.design import design
from uuvsynth.study.verification import verify

from helpers import BAD, DATA


def test_remus100_limits_follow_from_the_cited_data():
    """Each limit recomputed from Fossen's remus100.py data as docs/verification.md derives it."""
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


# BlueROV2 Heavy, from the cited data. Wu (2018), thruster configuration matrix, rows [X, Y, Z, K, M, N],
# columns thrusters 1–8 with Wu's own signs, as printed (3–4 figures).
WU = np.array([[0.707, 0.707, -0.707, -0.707, 0, 0, 0, 0],
               [-0.707, 0.707, -0.707, 0.707, 0, 0, 0, 0],
               [0, 0, 0, 0, -1, 1, 1, -1],
               [0.06, -0.06, 0.06, -0.06, -0.218, -0.218, 0.218, 0.218],
               [0.06, 0.06, -0.06, -0.06, 0.12, -0.12, 0.12, -0.12],
               [-0.1888, 0.1888, 0.1888, -0.1888, 0, 0, 0, 0]])
# ArduSub's VECTORED_6DOF factors point each column along the thruster's forward (stronger) thrust:
# opposite to Wu's sign for the horizontal thrusters 1–4, and downward for the vertical 5–8.
FORWARD = np.array([-1, -1, -1, -1, -1, 1, 1, -1])
F_FWD, F_REV = 5.25 * 9.80665, 4.07 * 9.80665  # T200 at 16 V (Blue Robotics data), N


def geometry_allocation():
    """``[d; r × d]`` per thruster from the positions and forward directions, written out."""
    h, v, c = (0.156, 0.111, 0.085), (0.12, 0.218, 0.0), math.sqrt(0.5)
    r = [(h[0], h[1], h[2]), (h[0], -h[1], h[2]), (-h[0], h[1], h[2]), (-h[0], -h[1], h[2]),
         (v[0], v[1], 0), (v[0], -v[1], 0), (-v[0], v[1], 0), (-v[0], -v[1], 0)]
    d = [(-c, c, 0), (-c, -c, 0), (c, c, 0), (c, -c, 0)] + [(0, 0, 1)] * 4
    return np.vstack([np.array(d).T, np.cross(r, d).T])


def corner_scale(B, tau):
    """Largest s with s·[τ, K = 0] = B f for some −F_REV ≤ f ≤ F_FWD (one corner at a time)."""
    t = np.insert(np.asarray(tau, dtype=float), 3, 0.0)
    res = linprog(np.r_[np.zeros(8), -1.0], A_eq=np.hstack([B, -t[:, None]]), b_eq=np.zeros(6),
                  bounds=[(-F_REV, F_FWD)] * 8 + [(0, None)], method="highs")
    return res.x[-1]


def test_bluerov2_allocation_is_wus_matrix_along_ardusubs_forward_thrust():
    """Module geometry = Wu's printed matrix with ArduSub's forward directions; atol: half a unit of
    Wu's third decimal."""
    np.testing.assert_allclose(BlueROV2HeavyActuators().allocation(), WU * FORWARD, rtol=0, atol=5e-4)
    np.testing.assert_allclose(BlueROV2HeavyActuators().allocation(), geometry_allocation(), rtol=0, atol=1e-15)


def test_bluerov2_authority_follows_from_the_thrust_curve_by_hand():
    """Single-DOF reach, by hand: the horizontal thrusters at 45° give X, Y with two forward and two
    reversed; heave up is the weaker sign (four reversed); pitch needs the front verticals reversed
    and the rear ones forward at the same strength (Z = 0), so reverse thrust bounds it. LP tolerance
    1e-7 on forces of ~100 N."""
    s, xh, yh, xv = math.sqrt(2), 0.156, 0.111, 0.12
    a = BlueROV2HeavyActuators()
    by_hand = [s * (F_FWD + F_REV), s * (F_FWD + F_REV), 4 * F_REV, 4 * xv * F_REV, s * (xh + yh) * (F_FWD + F_REV)]
    np.testing.assert_allclose(a.authority(), by_hand, rtol=1e-7)
    # both signs count: down is the stronger one, and the box takes the weaker
    B = geometry_allocation()
    assert corner_scale(B, [0, 0, 1, 0, 0]) == pytest.approx(4 * F_FWD, rel=1e-7)
    assert corner_scale(B, [0, 0, -1, 0, 0]) == pytest.approx(4 * F_REV, rel=1e-7)


@pytest.mark.slow
def test_bluerov2_limits_are_the_largest_reachable_box():
    """Every corner of the preset's box is reachable (K = 0) and at least one is only just: the box
    is inside the attainable set and cannot grow. Independent LPs, one per corner."""
    a = BlueROV2HeavyActuators()
    box, B = np.array(a.limits()), geometry_allocation()
    assert np.allclose(box / np.array(a.authority()), box[0] / a.authority()[0])  # the authority's shape
    scales = [corner_scale(B, np.array(sig) * box) for sig in itertools.product((1, -1), repeat=5)]
    assert min(scales) == pytest.approx(1.0, rel=1e-7)
    assert box[0] < 0.5 * a.authority()[0]  # surge, sway and yaw share the four horizontal thrusters


@pytest.mark.slow
def test_bluerov2_lag_has_the_mean_delay_of_the_thruster_response():
    """T = ∫ (1 − y_step) dt of K(s) = (6136 s + 108700)/(s³ + 89 s² + 9258 s + 108700), unit gain."""
    a = BlueROV2HeavyActuators()
    t = np.linspace(0.0, 3.0, 300_001)  # slowest pole 13.2 1/s: e^{-13.2·3} ≈ 1e-17
    _, y = step((a.lag_num, a.lag_den), T=t)
    assert y[-1] == pytest.approx(1.0, abs=1e-12)
    T = np.trapezoid(1.0 - y, t)  # the trapezoid's h²/12 end term vanishes: y' = 0 at both ends
    np.testing.assert_allclose(a.time_constants(), T, rtol=1e-6)


def test_every_preset_resolves_and_bounds_the_linear_model():
    assert set(PRESETS) == set(ACTUATOR_PRESETS)
    p = VehicleParameters()
    act = resolve(ActuatorSettings(preset="bluerov2-heavy"), p)
    np.testing.assert_allclose(act.limits, BlueROV2HeavyActuators().limits(), rtol=1e-12)
    np.testing.assert_allclose(act.accel_limit * p.M_diag, act.limits, rtol=1e-12)
    assert "BlueROV2 Heavy" in act.source


@pytest.mark.slow
def test_verify_flies_the_bluerov2_preset_from_the_command_line(cli):
    r = cli("verify", DATA / "short_fixed.yaml", "--model", "nonlinear", "--no-baseline",
            "--duration", "1", "--actuators", "bluerov2-heavy", "--json")
    assert r.exit_code in (0, 1), r.stderr
    act = json.loads(r.stdout)["impairments"]["actuators"]
    assert "BlueROV2 Heavy preset" in act["source"]
    np.testing.assert_allclose(act["limits"], BlueROV2HeavyActuators().limits(), rtol=1e-12)


def test_unknown_preset_is_one_line_exit_2_naming_the_presets(cli):
    r = cli("verify", BAD / "actuators_preset_typo.yaml")
    assert r.exit_code == 2, r.stdout
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in r.stdout + r.stderr
    assert "actuators_preset_typo.yaml: verify.actuators.preset: must be one of remus100, bluerov2-heavy" in err
    assert "did you mean 'bluerov2-heavy'?" in err


@pytest.fixture(scope="module")
def short():
    top = load_topology(DATA / "short_fixed.yaml")
    return top, design(top).synthesis.gains


LIMITS = (40.0, 30.0, 30.0, 3.0, 2.0)


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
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
    truth = np.tile(d_true, (top.n_followers, 1))  # the constant term, on every follower
    # applied: d (what the DESO must estimate) is the real disturbance, and d̂ has converged to it
    np.testing.assert_allclose(tr_a.d, np.broadcast_to(truth, tr_a.d.shape), atol=1e-9)
    assert np.abs(tr_a.x_hat[final, :, 0, 2] - truth[:, 0]).max() < 1e-2
    # commanded: d̂ absorbs the deficit u − sat(u) and drifts away from the real disturbance
    assert np.abs(tr_c.x_hat[final, :, 0, 2] - truth[:, 0]).max() > 0.1
    assert np.all(tr_a.series.saturated[final]) and np.all(tr_c.series.saturated[final])
