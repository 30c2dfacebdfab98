"""Vehicle model (SPEC A2) and feedback linearisation (SPEC A3)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate as si

from uuvsynth.sim.models import (
    NOMINAL,
    ForceTerms,
    J,
    Kinematics,
    Plant,
    VehicleParameters,
    acceleration,
    coriolis,
    damping,
    energy,
    feedback_linearization,
    output_acceleration,
    restoring,
)

RNG = np.random.default_rng(20261213)


def random_states(n: int, max_pitch: float = 1.3):
    """States away from the pitch singularity: |θ| ≤ 1.3 rad (74°)."""
    eta = RNG.uniform(-5, 5, (n, 5))
    eta[:, 3] = RNG.uniform(-max_pitch, max_pitch, n)
    eta[:, 4] = RNG.uniform(-np.pi, np.pi, n)
    nu = RNG.uniform(-2, 2, (n, 5))
    return eta, nu


def test_parameters_are_the_remus_table():
    p = VehicleParameters()
    np.testing.assert_allclose(p.M_diag, [30.48 + 0.93, 30.48 + 35.5, 30.48 + 35.5, 3.45 + 4.88, 3.45 + 4.88])
    assert p.z_B < 0 and p.W == pytest.approx(30.48 * 9.81)
    with pytest.raises(ValueError):
        p.M_diag[0] = 0.0  # cached arrays are read-only


def test_feedback_linearisation_is_exact_with_a_matched_model():
    eta, nu = random_states(2000)
    u = RNG.normal(0, 3, (2000, 5))
    tau = feedback_linearization(NOMINAL, eta, nu, u)
    nu_dot = acceleration(NOMINAL, eta, nu, tau)
    np.testing.assert_allclose(output_acceleration(eta, nu, nu_dot), u, rtol=0, atol=1e-9)


def test_mismatch_appears_as_lumped_disturbance():
    """(48) with M̂ = M: d = J M⁻¹ [(Ĉ − C)ν + (D̂ − D)ν + (ĝ − g)]."""
    eta, nu = random_states(500)
    u = RNG.normal(0, 1, (500, 5))
    plant = Plant.uncertain(1.7)
    nu_dot = acceleration(plant, eta, nu, feedback_linearization(NOMINAL, eta, nu, u))
    d = output_acceleration(eta, nu, nu_dot) - u
    terms = ForceTerms.of(NOMINAL.params, eta, nu)
    expected = Kinematics(eta).apply((terms.total(NOMINAL) - terms.total(plant)) / NOMINAL.params.M_diag)
    np.testing.assert_allclose(d, expected, atol=1e-9)


def test_kinematics_products_match_the_matrices():
    eta, nu = random_states(300)
    x = RNG.normal(size=(300, 5))
    kin, Jm = Kinematics(eta), J(eta)
    np.testing.assert_allclose(kin.apply(x), np.einsum("nij,nj->ni", Jm, x), atol=1e-12)
    np.testing.assert_allclose(kin.inverse_apply(x), np.linalg.solve(Jm, x[..., None])[..., 0], atol=1e-9)
    np.testing.assert_allclose(kin.dot_apply(nu), np.einsum("nij,nj->ni", kin.dot_matrix(nu), nu), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(Jm), 1 / np.cos(eta[:, 3]), rtol=1e-10)


def test_J_dot_is_the_time_derivative_of_J():
    """``Kinematics.dot_matrix`` (J̇) against a central difference of J along η̇ = J ν."""
    eta, nu = random_states(200)
    eta_dot = Kinematics(eta).apply(nu)
    h = 1e-6
    fd = (J(eta + h * eta_dot) - J(eta - h * eta_dot)) / (2 * h)
    np.testing.assert_allclose(Kinematics(eta).dot_matrix(nu), fd, rtol=1e-6, atol=1e-7)


def test_coriolis_does_no_work():
    _, nu = random_states(1000)
    power = np.sum(nu * coriolis(VehicleParameters(), nu), axis=1)
    np.testing.assert_allclose(power, 0.0, atol=1e-10 * np.max(np.abs(nu)) ** 3 * 100)


def test_damping_and_restoring_signs():
    p = VehicleParameters()
    _, nu = random_states(500)
    assert np.all(np.sum(nu * damping(p, nu), axis=1) >= 0)  # damping dissipates
    eta = np.zeros((3, 5))
    eta[:, 3] = [-0.3, 0.0, 0.3]
    g = restoring(p, eta)[:, 3]
    assert g[0] < 0 < g[2] and g[1] == 0  # the moment opposes the pitch (CB above CG)


@pytest.mark.slow
def test_open_loop_plant_dissipates_energy():
    """τ = 0: dE/dt = −νᵀD(ν)ν ≤ 0, integrated independently with scipy's solve_ivp."""
    p = VehicleParameters()
    eta0, nu0 = random_states(3, max_pitch=0.8)

    def rhs(t, y):
        eta, nu = y[:15].reshape(3, 5), y[15:].reshape(3, 5)
        nu_dot = acceleration(NOMINAL, eta, nu, np.zeros((3, 5)))
        return np.r_[Kinematics(eta).apply(nu).ravel(), nu_dot.ravel()]

    sol = si.solve_ivp(rhs, (0, 20), np.r_[eta0.ravel(), nu0.ravel()], rtol=1e-10, atol=1e-12,
                       t_eval=np.linspace(0, 20, 401))
    E = np.array([energy(p, y[:15].reshape(3, 5), y[15:].reshape(3, 5)) for y in sol.y.T])  # (T, 3)
    assert np.all(np.diff(E, axis=0) <= 1e-9 * E[0])
    assert np.all(E[-1] < 0.05 * E[0])
    # The rate itself, at the samples, against the dissipation formula.
    for y in sol.y.T[::50]:
        eta, nu = y[:15].reshape(3, 5), y[15:].reshape(3, 5)
        nu_dot = acceleration(NOMINAL, eta, nu, np.zeros((3, 5)))
        dE = np.sum(p.M_diag * nu * nu_dot, axis=1) - p.z_B * p.W * np.sin(eta[:, 3]) * nu[:, 3]
        np.testing.assert_allclose(dE, -np.sum(nu * damping(p, nu), axis=1), atol=1e-9)
