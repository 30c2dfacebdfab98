"""Impairments of a real acoustic network (sampling, noise, latency, delay, loss) and their limits."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml

from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.io.scenario import ActuatorSettings, CommsSettings, LeaderSettings, SensingSettings, VerifySettings
from uuvsynth.sim.actuators import resolve
from uuvsynth.sim.closedloop import ClosedLoop, Leader, Run
from uuvsynth.sim.impairments import Network
from uuvsynth.sim.models import NOMINAL
from uuvsynth.study.design import design
from uuvsynth.study.verification import verify

from helpers import CONFIGS, DATA

DT = 1e-3


@pytest.fixture(scope="module")
def fixed():
    top = load_topology(CONFIGS / "paper_fixed.yaml")
    return top, design(top)


def make_network(fixed, sensing=SensingSettings(), comms=CommsSettings(), seed=0, n_steps=10_000):
    top, d = fixed
    graphs = d.analysis.graphs
    loop = ClosedLoop(graphs, d.synthesis.gains, [Run("linear", "deso")], [NOMINAL], NOMINAL,
                      np.zeros((top.n_followers, 5)), (), resolve(ActuatorSettings()), Leader.of(LeaderSettings()))
    return loop, Network(sensing, comms, graphs, loop, np.array([0]), [seed], DT, n_steps)


def state(rng, rows=4):
    return rng.normal(size=(rows, 5, 5))


@pytest.mark.slow
def test_sensing_noise_has_the_requested_standard_deviation(fixed):
    """y_i − (true sum) = Σ_links W_il n_l with n ~ N(0, σ²): standardised, it is N(0, 1).

    2000 samples × 4 followers per DOF: the sample standard deviation of a unit normal is within
    4/√(2K) of 1 and the mean within 4/√K of 0 (K = 8000), with probability above 0.9999.
    """
    sigma, sigma_angle = 0.05, 0.004
    loop, net = make_network(fixed, SensingSettings(rate=1 / DT, noise=sigma, angle_noise=sigma_angle))
    H, b = fixed[1].analysis.graphs[0].H, fixed[1].analysis.graphs[0].b[:, None]
    W = net.links.W[0]
    W = W if isinstance(W, np.ndarray) else W.toarray()  # NumPy for small fleets, CSR for large ones
    spread = np.sqrt((W**2).sum(axis=1))[:, None]  # per follower: √(Σ_l W_il²)
    rng = np.random.default_rng(1)
    z = []
    for k in range(2000):
        X, p0 = state(rng), rng.normal(size=5)
        net.update(k, X, p0)
        resid = net.held(0).y - (H @ X[:, :, 0] - b * p0)
        z.append(resid / (spread * np.array([sigma] * 3 + [sigma_angle] * 2)))
    z = np.concatenate(z)  # (8000, 5)
    K = z.shape[0]
    assert np.all(np.abs(z.std(axis=0) - 1) < 4 / np.sqrt(2 * K))
    assert np.all(np.abs(z.mean(axis=0)) < 4 / np.sqrt(K))


def test_sampling_holds_measurements_between_samples(fixed):
    loop, net = make_network(fixed, SensingSettings(rate=10.0))  # every 100 steps
    rng = np.random.default_rng(2)
    held = []
    for k in range(350):
        net.update(k, state(rng), rng.normal(size=5))
        held.append(net.held(0).y.copy())
    held = np.array(held)
    changes = np.flatnonzero(np.any(np.diff(held, axis=0) != 0, axis=(1, 2))) + 1
    np.testing.assert_array_equal(changes, [100, 200, 300])


@pytest.mark.parametrize("what", ["comms", "sensing"])
def test_a_pure_delay_shows_an_input_change_exactly_that_much_later(fixed, what):
    lag = 0.137  # s: 137 steps
    settings = dict(comms=CommsSettings(delay=lag)) if what == "comms" else dict(sensing=SensingSettings(latency=lag))
    loop, net = make_network(fixed, **settings)
    X = np.zeros((4, 5, 5))
    k0 = 50
    seen = []
    for k in range(400):
        if k == k0:
            X = X.copy()
            X[1, :, 2 if what == "comms" else 0] = 1.0  # follower F2's estimate p̂ (comms) or position (sensing)
        net.update(k, X, np.zeros(5))
        h = net.held(0)
        seen.append((h.rx_p if what == "comms" else h.y).copy())
    seen = np.array(seen)
    first = int(np.flatnonzero(np.any(seen != seen[0], axis=(1, 2)))[0])
    assert first == k0 + round(lag / DT)


@pytest.mark.slow
def test_measured_packet_loss_matches_the_probability(fixed):
    """Each packet on each link is lost independently: the count is binomial(n, p); 4σ tolerance."""
    p = 0.3
    loop, net = make_network(fixed, comms=CommsSettings(rate=1 / DT, loss=p))
    rng = np.random.default_rng(3)
    for k in range(3000):
        net.update(k, state(rng), rng.normal(size=5))
    n = net.sent
    assert n == 3000 * net.links.count  # every directed link and every leader link, every packet
    assert abs(net.lost / n - p) < 4 * np.sqrt(p * (1 - p) / n)


def test_a_lost_packet_keeps_the_last_value_received(fixed):
    loop, net = make_network(fixed, comms=CommsSettings(rate=1 / DT, loss=0.5))
    rng = np.random.default_rng(4)
    sent = []
    for k in range(200):
        X = state(rng)
        net.update(k, X, np.zeros(5))
        sent.append(X[:, :, 2].copy())
        if k >= 1:
            # what link (recv ← send) holds is the sender's p̂ of its latest received packet
            for l, s in enumerate(net.links.send):
                assert any(np.array_equal(net.received[0, l, :5], past[s]) for past in sent[::-1])


def test_noise_and_loss_have_their_own_streams(fixed):
    """Switching the loss on leaves the noise realisation unchanged, and vice versa."""
    rng_states = []
    for comms in (CommsSettings(), CommsSettings(rate=10.0, loss=0.4)):
        loop, net = make_network(fixed, SensingSettings(rate=10.0, noise=0.05), comms)
        rng = np.random.default_rng(5)
        for k in range(301):
            net.update(k, state(rng), np.zeros(5))
        rng_states.append(net.sensed[2].copy())
    np.testing.assert_array_equal(*rng_states)


@pytest.mark.slow
def test_ideal_limits_recover_the_idealised_run_exactly():
    """Every impairment written out at its ideal value — continuous, noiseless, instantaneous and
    lossless, with extrapolation on (an instantaneous channel leaves nothing to predict), no actuator
    limits — flies exactly the run of the same file without those sections; the impaired file, as
    the check that the comparison tells runs apart, does not."""
    doc = yaml.safe_load((DATA / "short_fixed.yaml").read_text())
    plain = parse_topology(doc, "plain.yaml")
    ideal = parse_topology({**doc, "verify": {
        **doc["verify"],
        "sensing": {"rate": None, "noise": 0.0, "angle_noise": 0.0, "latency": 0.0},
        "comms": {"rate": None, "delay": 0.0, "loss": 0.0, "extrapolate": True},
        "actuators": {},
    }}, "ideal.yaml")
    impaired = parse_topology({**doc, "verify": {
        **doc["verify"], "sensing": {"rate": 20, "noise": 0.01, "latency": 0.05}, "comms": {"rate": 10, "delay": 0.1},
    }}, "impaired.yaml")
    assert ideal.verify != plain.verify  # two different files, not one run twice
    gains = design(plain).synthesis.gains
    a, b = verify(plain, gains, plain.verify), verify(ideal, gains, ideal.verify)
    assert b.settings.idealised and a.models == b.models
    short = {"model": "linear", "baseline": False, "duration": 2.0}
    assert verify(impaired, gains, replace(impaired.verify, **short)).models != verify(
        plain, gains, replace(plain.verify, **short)).models


@pytest.mark.slow
def test_unreached_limits_change_nothing_but_rounding():
    """Limits no demand reaches: τ is clipped to itself and the DESO integrates the applied input,
    recovered by inverting the linearisation (48) on the nominal model — equal up to rounding."""
    top = load_topology(DATA / "short_fixed.yaml")
    gains = design(top).synthesis.gains
    huge = replace(top.verify, actuators=ActuatorSettings(limits=(1e9,) * 5, accel_limit=(1e9,) * 5))
    a, b = verify(top, gains, top.verify), verify(top, gains, huge)
    for ra, rb in zip(a.models, b.models):
        for law in ("deso", "baseline"):
            for key in ("e_p", "e_v", "peak_u", "min_distance"):
                assert getattr(getattr(rb, law), key) == pytest.approx(getattr(getattr(ra, law), key), rel=1e-9)
        assert rb.deso.e_d == pytest.approx(ra.deso.e_d, rel=1e-6, abs=1e-12)
        assert rb.deso.saturation_fraction == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("channel", ["sensing", "comms"])
def test_sampling_at_the_grid_rate_approaches_the_idealised_run(channel):
    """ZOH at every step is a delay of at most dt: the metrics move by O(dt), not more."""
    top = load_topology(DATA / "short_fixed.yaml")
    gains = design(top).synthesis.gains
    base = replace(top.verify, model="linear", baseline=False)
    a = verify(top, gains, base).models[0].deso
    at_grid = {"sensing": SensingSettings(rate=1 / base.dt)} if channel == "sensing" else {
        "comms": CommsSettings(rate=1 / base.dt)}
    b = verify(top, gains, replace(base, **at_grid)).models[0].deso
    assert b.e_p == pytest.approx(a.e_p, rel=0.05) and b.e_v == pytest.approx(a.e_v, rel=0.05)


@pytest.mark.slow
def test_runs_are_reproducible_and_noise_does_not_change_the_start():
    top = load_topology(DATA / "short_fixed.yaml")
    gains = design(top).synthesis.gains
    noisy = replace(top.verify, model="linear", duration=2.0, sensing=SensingSettings(rate=10.0, noise=0.05))
    v1, v2 = verify(top, gains, noisy, record=True), verify(top, gains, noisy, record=True)
    clean = verify(top, gains, replace(noisy, sensing=SensingSettings()), record=True)
    np.testing.assert_array_equal(v1.trajectories[0].series.e_p, v2.trajectories[0].series.e_p)
    np.testing.assert_array_equal(v1.trajectories[0].p[0], clean.trajectories[0].p[0])
    assert not np.array_equal(v1.trajectories[0].series.e_p, clean.trajectories[0].series.e_p)
    other = verify(top, gains, replace(noisy, seed=1), record=True)
    assert not np.array_equal(other.trajectories[0].p[0], v1.trajectories[0].p[0])


@pytest.mark.slow
def test_held_packets_match_an_independent_sampled_data_simulation():
    """Two followers on a line, the leader pinning the first; estimates broadcast at 10 Hz and held.

    Written out here without uuvsynth's network machinery: per-follower RK4 at dt on
    (p, v, p̂, v̂, d̂), with the neighbours' [p̂, v̂] and the leader's [p_0, v_0] refreshed every 100
    steps. The two must agree to rounding.
    """
    from uuvsynth.io.config import parse_topology
    from uuvsynth.io.scenario import DisturbanceTerm
    from uuvsynth.sim.simulation import simulate

    top = parse_topology({"followers": 2, "edges": [[1, 2]], "leader": [1]}, "two.yaml")
    d = design(top)
    l1, l2, l3 = d.synthesis.L_s
    k1, k2 = d.synthesis.K_s
    dist = np.array([0.2, -0.1, 0.05, 0.0, 0.01])
    T, rate = 3.0, 10.0
    s = VerifySettings(model="linear", baseline=False, duration=T, dt=DT, integrator="rk4", record_dt=T,
                       disturbance=(DisturbanceTerm("constant", tuple(dist)),), comms=CommsSettings(rate=rate))
    tr = simulate(top, d.analysis.graphs, d.synthesis.gains, settings=s)
    P0, V0 = np.array(LeaderSettings().start), np.array(LeaderSettings().velocity)
    A, b = np.array([[0.0, 1.0], [1.0, 0.0]]), np.array([1.0, 0.0])
    Ht = A.sum(1) + b
    X = np.zeros((2, 5, 5))
    X[:, :, 0] = X[:, :, 2] = tr.p[0]

    def f(t, X, nbr, lead):
        p, v, ph, vh, dh = (X[:, :, k] for k in range(5))
        rx_p, rx_v = A @ nbr[:, :5] + b[:, None] * lead[:5], A @ nbr[:, 5:] + b[:, None] * lead[5:]
        rel_p, rel_v = Ht[:, None] * ph - rx_p, Ht[:, None] * vh - rx_v
        y = (np.diag(Ht) - A) @ p - b[:, None] * (P0 + V0 * t)  # exact relative positions (sensing ideal)
        u = k1 * rel_p + k2 * rel_v - dh
        z = rel_p - y
        return np.stack([v, u + dist, vh - l1 * z, dh + u - l2 * z, -l3 * z], axis=2)

    period = round(1 / (rate * DT))
    for k in range(round(T / DT)):
        t = k * DT
        if k % period == 0:
            nbr, lead = np.concatenate([X[:, :, 2], X[:, :, 3]], axis=1), np.concatenate([P0 + V0 * t, V0])
        a = f(t, X, nbr, lead)
        b2 = f(t + DT / 2, X + DT / 2 * a, nbr, lead)
        c = f(t + DT / 2, X + DT / 2 * b2, nbr, lead)
        e = f(t + DT, X + DT * c, nbr, lead)
        X = X + DT / 6 * (a + 2 * b2 + 2 * c + e)
    np.testing.assert_allclose(tr.p[-1], X[:, :, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.x_hat[-1], X[:, :, 2:5], rtol=0, atol=1e-12)
