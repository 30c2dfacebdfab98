"""The network certificate (uuvsynth.certificate.network) against a brute-force simulation of the same event model.

The reference (tests/network_reference.py, ``Brute``) is written from the documentation's description of the impairments
(``docs/verification.md``, "The model of each impairment"), not from the module: one output
channel, relative to a leader at rest at the origin;
per grid step the exact exponential of the loop with the held inputs constant; sampling instants
``round(k / (rate dt))``, lags ``round(lag / dt)`` steps, samples in a FIFO, the first sample held
until the first delivery; ``y_i = Σ_j a_ij (p_i − p_j) + b_i p_i`` and ``Σ_j a_ij q_j`` with the weights
of the mode active when they are used. State-norm growth over many hyper-periods must match ρ_net.
"""

from __future__ import annotations

import json
import time
from collections import deque
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

import uuvsynth
from uuvsynth.certificate.network import law_radius, network_certificate
from uuvsynth.certificate.periodic import schedule_monodromy
from uuvsynth.graph.topology import topology_graphs
from uuvsynth.io.scenario import ActuatorSettings, CommsSettings, SensingSettings
from uuvsynth.lmi.channel import Gains
from uuvsynth.sim.simulation import simulate

from helpers import CONFIGS, ROOT
from network_reference import Brute

REALISTIC = CONFIGS / "paper_switching_remus100.yaml"
PAPER = CONFIGS / "paper_switching.yaml"


@pytest.fixture(scope="module")
def realistic():
    top = uuvsynth.load_topology(REALISTIC)
    return top, topology_graphs(top)


def slow_gains(lambda0: float) -> Gains:
    """Observer poles at −0.2 1/s and controller poles at −0.5 1/s at λ0 (the issue's stable design)."""
    L = np.array([0.6, 0.12, 0.008]) / lambda0  # (s + 0.2)³ = s³ + λ0 (l1 s² + l2 s + l3)
    K = np.array([-0.25, -1.0]) / lambda0  # (s + 0.5)² = s² − λ0 (k2 s + k1)
    return Gains(L, K, K)


CASES = {
    "realistic network, slow gains": (None, "slow", "deso"),
    "realistic network, slow gains, (101)": (None, "slow", "baseline"),
    "realistic network, default design (unstable)": (None, "default", "deso"),
    "3 Hz sensing, 7 Hz comms 0.13 s late (periods not whole steps)": (
        (SensingSettings(rate=3.0, latency=0.05), CommsSettings(rate=7.0, delay=0.13)), "slow", "deso"),
    "3 Hz sensing, 7 Hz comms, (101)": (
        (SensingSettings(rate=3.0, latency=0.05), CommsSettings(rate=7.0, delay=0.13)), "slow", "baseline"),
    "3 Hz sensing, 7 Hz comms, default design (unstable)": (
        (SensingSettings(rate=3.0, latency=0.05), CommsSettings(rate=7.0, delay=0.13)), "default", "deso"),
    "sensing only, 2 Hz, default design": ((SensingSettings(rate=2.0), CommsSettings()), "default", "deso"),
    "comms only, 10 Hz, default design": ((SensingSettings(), CommsSettings(rate=10.0)), "default", "deso"),
    "realistic network, timestamped packets, slow gains": (
        (SensingSettings(rate=10.0, latency=0.1), CommsSettings(rate=5.0, delay=0.2, extrapolate=True)),
        "slow", "deso"),
    "3 Hz / 7 Hz, timestamped packets, default design": (
        (SensingSettings(rate=3.0, latency=0.05), CommsSettings(rate=7.0, delay=0.13, extrapolate=True)), "default",
        "deso"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_rho_matches_brute_force_growth(realistic, case):
    top, graphs = realistic
    network, which, law = CASES[case]
    settings = top.verify if network is None else replace(top.verify, sensing=network[0], comms=network[1])
    lambda0 = uuvsynth.analyze(top).lambda0
    gains = slow_gains(lambda0) if which == "slow" else uuvsynth.design(
        top, uuvsynth.override_design(top.design, paper_strict=False, gamma=1.0)).synthesis.gains
    cert = network_certificate(top, graphs, gains, settings, laws=(law,))
    rho = (cert.deso if law == "deso" else cert.baseline).rho
    brute = Brute(top, graphs, gains, settings, law)
    assert brute.period * settings.dt == pytest.approx(cert.period)
    # The period map itself, by brute force: the same spectral radius to rounding (eigenvalues of a
    # product of ~100 well-conditioned step maps; relative 1e-7 leaves room for clustered ones).
    assert np.max(np.abs(np.linalg.eigvals(brute.monodromy()))) == pytest.approx(rho, rel=1e-7)
    # State-norm growth from t = 0 (start-up hold included): the norm ratio over `tail` periods
    # converges to ρ like (|μ2|/ρ)^m and is off by a bounded factor c (the dominant modes' share of
    # the norm); c^(1/tail) ≤ 1.1 for c ≤ 3. The cases are chosen away from ρ = 1, so stable and
    # unstable agree.
    growth = brute.growth(periods=40, tail=20)
    assert abs(np.log(growth / rho)) < np.log(1.1), (rho, growth)
    assert (rho < 1) == (growth < 1)
    assert abs(np.log(rho)) > np.log(1.1)  # each case is decisively stable or unstable


@pytest.mark.slow
@pytest.mark.parametrize("extrapolate", [False, True], ids=["as received", "timestamped"])
def test_simulator_decays_at_rho_net(realistic, extrapolate):
    """verify's own simulator (linear model, noise, loss, disturbance and thrust limits off): the
    norm of the whole error state (tracking and estimation, every follower) at the period ends
    shrinks by ρ_net per period. The leader is at rest for packets used
    as received (a moving leader adds the bias d̃_i v_0 · age, which only timestamps remove) and cruises
    at 0.5 m/s for timestamped ones, whose prediction of the leader is then exact."""
    top, graphs = realistic
    gains = slow_gains(uuvsynth.analyze(top).lambda0)
    v = top.verify
    leader = v.leader if extrapolate else replace(v.leader, velocity=(0.0,) * 5)
    settings = replace(v, sensing=replace(v.sensing, noise=0.0, angle_noise=0.0), disturbance="none",
                       comms=replace(v.comms, loss=0.0, extrapolate=extrapolate), actuators=ActuatorSettings(),
                       leader=leader, duration=60.0)
    rho = network_certificate(top, graphs, gains, settings).deso.rho
    tr = simulate(top, graphs, gains, model="linear", law="deso", settings=settings, record=True)
    at = np.round(np.arange(0.0, settings.duration + 1e-9, 2.0) / settings.record_dt).astype(int)  # period ends
    p0, v0 = tr.p0[at, None], tr.v0[at, None]
    errors = [tr.p[at] - p0 - tr.offsets, tr.v[at] - v0, tr.x_hat[at, :, :, 0] - p0 - tr.offsets,
              tr.x_hat[at, :, :, 1] - v0, tr.x_hat[at, :, :, 2]]
    norms = np.linalg.norm(np.stack(errors, axis=1).reshape(at.size, -1), axis=1)
    growth = (norms[-1] / norms[-21]) ** (1 / 20)
    assert abs(np.log(growth / rho)) < np.log(1.1), (rho, growth)  # tolerance as in the brute-force test


@pytest.mark.slow
def test_realistic_network_radii(realistic):
    """The issue's independent computation: the shipped designs diverge on this network, slow gains do not."""
    top, graphs = realistic
    lambda0 = uuvsynth.analyze(top).lambda0
    config = uuvsynth.design(top).synthesis.gains
    default = uuvsynth.design(top, uuvsynth.override_design(top.design, paper_strict=False, gamma=1.0)).synthesis.gains
    assert network_certificate(top, graphs, config).deso.rho > 1
    assert network_certificate(top, graphs, default).deso.rho > 10
    cert = network_certificate(top, graphs, slow_gains(lambda0))
    assert cert.certified and cert.deso.rho < 0.95
    assert cert.period == pytest.approx(2.0)


@pytest.mark.parametrize("path", [PAPER, REALISTIC], ids=["paper", "realistic"])
def test_ideal_limit_is_the_monodromy(path):
    """Continuous exact sensing and comms: the lifted map is the schedule's monodromy of the whole loop,
    block triangular in (tracking, estimation) errors, so ρ_net = max(ρ_obs, ρ_ctl) to rounding."""
    top = uuvsynth.load_topology(path)
    graphs = topology_graphs(top)
    gains = uuvsynth.design(top).synthesis.gains
    ideal = replace(top.verify, sensing=SensingSettings(), comms=CommsSettings())
    mono = schedule_monodromy(graphs, top.schedule, gains.L_s, gains.K_s)
    rho = law_radius(top, graphs, gains, ideal, "deso").rho
    assert rho == pytest.approx(max(mono.rho_obs, mono.rho_ctl), rel=1e-6)
    base = schedule_monodromy(graphs, top.schedule, gains.L_s, gains.baseline_K_s).rho_ctl
    assert law_radius(top, graphs, gains, ideal, "baseline").rho == pytest.approx(base, rel=1e-6)
    assert network_certificate(top, graphs, gains, ideal) is None  # nothing beyond the idealised certificate


def _water_tables() -> tuple[set, set]:
    """The cells of the default design's sensing and comms tables in ``docs/verification.md`` ("What
    real water does to the paper's method", measured by simulation) marked ✓ and "diverges", as
    (kind, rate or None, lag) — the certificate must agree with the simulation on each. Noise rows
    share one ρ_net (noise enters additively); a continuous, instant network is the idealised
    certificate, so those cells are left out."""
    lines = (ROOT / "docs" / "verification.md").read_text().splitlines()
    stable, diverges = set(), set()
    for kind, start in (("sensing", "**Sensing**"), ("comms", "**Communication**")):
        i = next(k for k, line in enumerate(lines) if line.startswith(start))
        i = next(k for k in range(i, len(lines)) if lines[k].startswith("|"))
        header = [c.strip() for c in lines[i].strip("|").split("|")[1:]]
        rates = [None if c == "continuous" else float(c.split()[0]) for c in header]
        for line in lines[i + 2:]:
            if not line.startswith("|"):
                break
            label, *cells = (c.strip() for c in line.strip("|").split("|"))
            lag = float(label.split()[1]) if kind == "comms" else 0.0
            for rate, cell in zip(rates, cells, strict=True):
                if rate is None and lag == 0.0:
                    continue
                if cell.endswith("✓"):
                    stable.add((kind, rate, lag))
                elif cell == "diverges":
                    diverges.add((kind, rate, lag))
    return stable, diverges


DOCS_STABLE, DOCS_DIVERGES = _water_tables()


@pytest.fixture(scope="module")
def paper():
    top = uuvsynth.load_topology(PAPER)
    return top, topology_graphs(top), uuvsynth.design(top).synthesis.gains


def _network(top, kind, rate, lag):
    if kind == "sensing":
        return replace(top.verify, sensing=SensingSettings(rate=rate, latency=lag))
    return replace(top.verify, comms=CommsSettings(rate=rate, delay=lag))


# The lag without a rate (a sample at every grid step in flight) is the one slow cell.
@pytest.mark.parametrize("cell", [pytest.param(c, marks=pytest.mark.slow) if c[1] is None else c
                                  for c in sorted(DOCS_STABLE | DOCS_DIVERGES, key=str)], ids=str)
def test_docs_realism_tables(paper, cell):
    top, graphs, gains = paper
    cert = network_certificate(top, graphs, gains, _network(top, *cell))
    assert cert.deso.rho is not None
    assert cert.certified == (cell in DOCS_STABLE), cert.deso


@pytest.mark.slow
def test_hyper_period_over_the_limit_names_the_key_and_rates_that_fit(realistic):
    top, graphs = realistic
    gains = uuvsynth.design(top).synthesis.gains
    settings = replace(top.verify, comms=CommsSettings(rate=1.2345, delay=0.2))
    with pytest.raises(uuvsynth.ConfigError, match=r"verify\.comms\.rate: the network's hyper-period") as exc:
        network_certificate(top, graphs, gains, settings)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(REALISTIC))
    fits = [float(x) for x in msg.split("that fit: ")[1].removesuffix(" Hz").split(", ")]
    assert fits
    for rate in fits:  # every rate offered is certifiable
        assert network_certificate(top, graphs, gains, replace(settings, comms=CommsSettings(rate=rate))) is not None



def test_design_fails_on_its_network_and_the_gains_file_records_it(tmp_path, cli):
    out = tmp_path / "r.gains.json"
    r = cli("design", REALISTIC, "-o", out)
    assert r.exit_code == 1, r.output
    lines = r.stdout.splitlines()
    head = "  network (sensing 10 Hz, latency 0.1 s; comms 5 Hz, delay 0.2 s): ρ_net = "
    assert any(x.startswith(head) for x in lines)
    assert any(x.startswith("  not certified: network certificate: ρ_net = ") for x in lines)
    assert any("does not change ρ_net" in x for x in lines) and any("saturation" in x for x in lines)
    doc = json.loads(out.read_text())
    net = doc["certificate"]["network"]
    assert set(net) >= {"certified", "rho", "period", "method", "mean_square_rho", "margins", "predicted"}
    assert net["certified"] is False and net["rho"] > 1 and net["period"] == 2.0 and net["method"] == "dense"
    assert doc["certificate"]["certified"] is False
    # certify --gains recomputes the same verdict from the numbers: no mismatch warning, exit 1
    r = cli("certify", "--gains", out, REALISTIC, "--json")
    assert r.exit_code == 1 and "warning" not in r.stderr
    assert json.loads(r.stdout)[0]["network"]["rho"] == pytest.approx(net["rho"], rel=1e-12)
    r = cli("certify", REALISTIC)
    assert r.exit_code == 1 and "ρ_net = " in r.stdout


def test_files_without_a_network_have_no_network_output(tmp_path, cli):
    out = tmp_path / "p.gains.json"
    r = cli("design", PAPER, "-o", out, "--json")
    assert r.exit_code == 0
    assert "network" not in json.loads(out.read_text())["certificate"]
    assert "network" not in r.stdout and "ρ_net" not in cli("certify", PAPER).stdout


@pytest.mark.slow
def test_verify_header_certifies_the_network_flown(cli):
    r = cli("verify", PAPER, "--model", "linear", "--no-baseline", "--duration", "0.1")
    assert "ρ_net" not in r.stdout
    r = cli("verify", PAPER, "--model", "linear", "--no-baseline", "--duration", "0.1", "--delay", "0.3", "--json")
    doc = json.loads(r.stdout)
    assert doc["certificate"]["network"]["rho"] > 1 and doc["gains"]["certified"] is False
    r = cli("verify", PAPER, "--model", "linear", "--no-baseline", "--duration", "0.1", "--sensing-rate", "10")
    assert "  gains: designed from the topology (certified)" in r.stdout
    assert any(x.startswith("  network (sensing 10 Hz): ρ_net = 0.33") for x in r.stdout.splitlines())


@pytest.mark.slow
def test_margins_are_the_last_point_of_a_certified_prefix(realistic):
    """Each margin: certified at its grid point, not at the next; "none"/"above" at the ends."""
    from uuvsynth.certificate.network import MARGIN_STEP, network_margins

    top, graphs = realistic
    gains = slow_gains(uuvsynth.analyze(top).lambda0)
    m = network_margins(top, graphs, gains)
    assert set(m) == {"delay", "comms_rate", "latency", "sensing_rate"}
    v = top.verify

    def stable(sensing=None, comms=None):
        net = replace(v, sensing=replace(v.sensing, **(sensing or {})), comms=replace(v.comms, **(comms or {})))
        return network_certificate(top, graphs, gains, net).certified

    d = m["delay"]
    assert d.value is not None and not d.above and d.value > v.comms.delay  # these gains hold this network
    assert stable(comms={"delay": d.value}) and not stable(comms={"delay": d.value + MARGIN_STEP})
    r = m["comms_rate"]
    assert r.value is not None and stable(comms={"rate": r.value})
    assert not stable(comms={"rate": 1 / (1 / r.value + MARGIN_STEP)})
    assert m["latency"].above and m["sensing_rate"].above  # the whole range scanned passes
    assert stable(sensing={"latency": 1.0}) and stable(sensing={"rate": 1.0})


@pytest.mark.slow
def test_analyze_network_prints_margins_and_needs_a_network(cli):
    r = cli("analyze", REALISTIC, "--network", "--json")
    assert r.exit_code == 0, r.output
    margins = json.loads(r.stdout)["certificate"]["network"]["margins"]
    assert set(margins) == {"delay", "comms_rate", "latency", "sensing_rate"}
    r = cli("analyze", REALISTIC, "--network")
    lines = r.stdout.splitlines()
    assert any(x.startswith("  comms delay margin ") and x.endswith("— this network: 0.2 s") for x in lines)
    r = cli("analyze", PAPER, "--network")
    assert r.exit_code == 2 and r.stdout == ""
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and str(PAPER) in err and ": verify.comms: " in err


@pytest.mark.slow
def test_predicted_noise_error_matches_simulated_runs(realistic):
    """The periodic Lyapunov prediction against the same statistic measured over seeded runs of verify's
    simulator (what `verify --runs` stacks): the worst vehicle's sqrt(mean ‖p_i − p_0 − r_i‖²) and
    sqrt(mean ‖d̂_i‖²) in steady state. Noise only: no disturbance, leader at rest (no hold bias), exact
    start. Tolerance: four standard errors of the measured mean square, from the spread over the seeds."""
    from uuvsynth.certificate.network import predicted_noise
    from uuvsynth.io.scenario import StartSettings
    from uuvsynth.sim.closedloop import Run
    from uuvsynth.sim.simulation import simulate_runs

    top, graphs = realistic
    gains = uuvsynth.design(top, uuvsynth.override_design(top.design, paper_strict=False, gamma=1.0)).synthesis.gains
    v = top.verify
    s = replace(v, sensing=SensingSettings(rate=10, noise=0.02, angle_noise=0.003), comms=CommsSettings(),
                disturbance="none", actuators=ActuatorSettings(), leader=replace(v.leader, velocity=(0.0,) * 5),
                start=StartSettings(spread=0.0, yaw=0.0), duration=40.0)
    cert = network_certificate(top, graphs, gains, s)
    assert cert.certified and cert.predicted == predicted_noise(top, graphs, gains, s)
    runs = simulate_runs(top, graphs, gains, [Run("linear", "deso", seed=k) for k in range(16)], settings=s)
    keep = runs[0].t >= 10.0  # ρ_net ≈ 0.33 per 2 s: the covariance is stationary well before
    for key, err in (("e_p_rms", lambda tr: tr.p[keep] - tr.p0[keep, None] - tr.offsets),
                     ("e_d_rms", lambda tr: tr.x_hat[keep, :, :, 2])):
        per_seed = np.array([np.mean(np.sum(err(tr) ** 2, axis=2), axis=0) for tr in runs])  # (seeds, N)
        worst = int(np.argmax(per_seed.mean(axis=0)))
        ms, se = per_seed[:, worst].mean(), per_seed[:, worst].std(ddof=1) / np.sqrt(len(runs))
        assert abs(cert.predicted[key] ** 2 - ms) < 4 * se, (key, cert.predicted[key], np.sqrt(ms), se / ms)


def brute_loss_growth(top, graphs, gains, settings, runs: int, periods: int, tail: int) -> float:
    """Monte-Carlo growth per period of E‖x‖² under per-link Bernoulli packet loss (docs/network.md model:
    each directed follower link keeps its own last packet), many runs at once, flows per interval."""
    from uuvsynth.certificate.events import mode_signal

    dt, n = settings.dt, top.n_followers
    s, c = settings.sensing, settings.comms
    H = [g.dense_H() for g in graphs]
    union = [(i, j) for i in range(n) for j in range(n) if i != j and any(h[i, j] != 0 for h in H)]
    L = len(union)
    Wf = [np.array([[-h[i, j] if r == i else 0.0 for i, j in union] for r in range(n)]) for h in H]
    send = np.array([j for _, j in union])
    l1, l2, l3 = gains.L_s
    k1, k2 = gains.K_s
    size = 5 * n + n + 2 * L  # x, held sensed positions, per-link packets [q_p; q_v]

    def rhs(m, w):
        _, v, ph, vh, dh = w[:5 * n].reshape(5, n)
        ys, qp, qv = w[5 * n:6 * n], w[6 * n:6 * n + L], w[6 * n + L:]
        d_t = np.diag(H[m])
        rel_p, rel_v = d_t * ph - Wf[m] @ qp, d_t * vh - Wf[m] @ qv
        u = k1 * rel_p + k2 * rel_v - dh
        zeta = rel_p - H[m] @ ys
        return np.concatenate([v, u, vh - l1 * zeta, dh + u - l2 * zeta, -l3 * zeta, np.zeros(n + 2 * L)])

    J = {m: np.array([rhs(m, e) for e in np.eye(size)]).T for m in range(len(graphs))}
    period = Brute(top, graphs, gains, settings, "deso").period  # the hyper-period found by brute force
    total = periods * period
    modes = mode_signal(top, total, dt, 0)
    samp_s = {int(np.round(j / (s.rate * dt))) for j in range(int(total * dt * s.rate) + 2)}
    samp_c = {int(np.round(j / (c.rate * dt))) for j in range(int(total * dt * c.rate) + 2)}
    lag_s, lag_c = round(s.latency / dt), round(c.delay / dt)
    cuts = sorted({k for k in samp_s | samp_c | {k + lag_s for k in samp_s} | {k + lag_c for k in samp_c}
                   | set(range(0, total, period)) | set((np.flatnonzero(np.diff(modes)) + 1).tolist()) if k < total})
    rng = np.random.default_rng(7)
    w = np.zeros((size, runs))
    w[:5 * n] = rng.standard_normal((5 * n, runs))
    fifo_s, fifo_c, started, m2 = deque(), deque(), False, []
    flows = {}
    for k, nxt in zip(cuts, cuts[1:] + [total]):
        if k % period == 0:
            m2.append(np.mean(np.sum(w[:5 * n] ** 2, axis=0)))
        if k in samp_s:
            if not started:
                w[5 * n:6 * n] = w[:n]
            fifo_s.append((k + lag_s, w[:n].copy()))
        while fifo_s and fifo_s[0][0] == k:
            w[5 * n:6 * n] = fifo_s.popleft()[1]
        if k in samp_c:
            pkt = w[2 * n:4 * n].copy()  # [p̂; v̂] of every sender
            if not started:
                w[6 * n:6 * n + L], w[6 * n + L:] = pkt[send], pkt[n + send]
            fifo_c.append((k + lag_c, pkt))
        started = True
        while fifo_c and fifo_c[0][0] == k:
            pkt = fifo_c.popleft()[1]
            got = rng.random((L, runs)) >= c.loss  # one draw per link per delivery
            w[6 * n:6 * n + L] = np.where(got, pkt[send], w[6 * n:6 * n + L])
            w[6 * n + L:] = np.where(got, pkt[n + send], w[6 * n + L:])
        key = (int(modes[k]), nxt - k)
        if key not in flows:
            flows[key] = expm(J[key[0]] * (key[1] * dt))
        w = flows[key] @ w
    m2.append(np.mean(np.sum(w[:5 * n] ** 2, axis=0)))
    return float((m2[-1] / m2[-1 - tail]) ** (1.0 / tail))


@pytest.mark.slow
@pytest.mark.parametrize("network", [
    (SensingSettings(rate=10.0, latency=0.1), CommsSettings(rate=5.0, delay=0.2, loss=0.8)),
    (SensingSettings(rate=3.0, latency=0.05), CommsSettings(rate=7.0, delay=0.13, loss=0.6)),
], ids=["realistic, 80 % loss", "3 Hz / 7 Hz, 60 % loss"])
def test_mean_square_rho_matches_monte_carlo(realistic, network):
    """E‖x‖² over 2000 runs grows by ρ_ms per period, not by ρ_net² (what it would be without loss).
    Tolerance ln 1.1 as for the growth above; the sample mean of ‖x‖² over 2000 runs is good to a
    few per cent, and its 40th root to well under 1 %."""
    from uuvsynth.certificate.network import mean_square_radius

    top, graphs = realistic
    gains = slow_gains(uuvsynth.analyze(top).lambda0)
    settings = replace(top.verify, sensing=network[0], comms=network[1])
    rho_ms = mean_square_radius(top, graphs, gains, settings)
    rho2 = network_certificate(top, graphs, gains, settings).deso.rho ** 2
    growth = brute_loss_growth(top, graphs, gains, settings, runs=2000, periods=60, tail=40)
    # (the second-moment map's leading eigenvalues rotate: 40 periods average their beat)
    assert abs(np.log(growth / rho_ms)) < np.log(1.1), (rho_ms, growth, rho2)
    assert rho_ms / rho2 > 1.2  # the loss matters in these cases: the test tells the two apart
    assert network_certificate(top, graphs, gains, settings).mean_square_rho == rho_ms


@pytest.mark.slow
def test_mean_square_rho_tends_to_rho_net_squared_without_loss(realistic):
    from uuvsynth.certificate.network import mean_square_radius

    top, graphs = realistic
    gains = slow_gains(uuvsynth.analyze(top).lambda0)
    settings = replace(top.verify, comms=replace(top.verify.comms, loss=1e-6))
    rho2 = network_certificate(top, graphs, gains, settings).deso.rho ** 2
    assert mean_square_radius(top, graphs, gains, settings, budget=60) == pytest.approx(rho2, rel=1e-4)


@pytest.mark.slow
def test_large_lifted_states_end_in_a_stated_undecided(paper):
    """Arnoldi out of budget, on the dense and on the sparse (expm_multiply) path of a large fleet:
    not resolved, saying so in words (never a hang, never a NaN), and the verdict is not certified."""
    top, graphs, gains = paper
    long_delay = replace(top.verify, comms=CommsSettings(delay=0.3))  # every step: 300 samples in flight
    r = law_radius(top, graphs, gains, long_delay, budget=0.0)
    assert r.rho is None and r.method == "Arnoldi" and r.stable is None
    assert r.unresolved().startswith("not resolved after ") and "budget" in r.unresolved()
    ring = uuvsynth.io.config.parse_topology(
        {"followers": 300, "edges": [[i, i % 300 + 1] for i in range(1, 301)], "leader": [1],
         "verify": {"comms": {"rate": 5, "delay": 0.2}}}, "ring300.yaml")
    t = time.perf_counter()
    cert = network_certificate(ring, topology_graphs(ring), gains, laws=("deso",), budget=1.0)
    assert time.perf_counter() - t < 30  # the budget bounds it (one period map is well under a second)
    assert cert.deso.rho is None and not cert.certified
    assert cert.reason.startswith("network certificate undecided: ρ_net not resolved after ")


@pytest.mark.slow
@pytest.mark.parametrize("network", ["sensing and comms", "comms only"])
def test_sparse_flows_agree_with_dense(realistic, monkeypatch, network):
    """Large fleets propagate between events either per follower (sensing and comms impaired: the loop
    is local, ``LocalFlow``) or with the action of the sparse exponential (expm_multiply: ideal sensing
    couples the current positions through H). On a small fleet forced onto those paths, the dense ρ_net
    (each is accurate to ~1e-12 per step; products of ~40)."""
    from uuvsynth.certificate.network import model as netmodel
    from uuvsynth.certificate.network.period import loop_model

    top, graphs = realistic
    gains = slow_gains(uuvsynth.analyze(top).lambda0)
    settings = replace(top.verify, comms=replace(top.verify.comms, extrapolate=True))
    if network == "comms only":
        settings = replace(settings, sensing=SensingSettings())
    dense = [law_radius(top, graphs, gains, settings, law).rho for law in ("deso", "baseline")]
    monkeypatch.setattr(netmodel, "DENSE_FLOW", 0)
    laws = ("deso", "baseline")
    models = [loop_model(graphs, gains, law, settings) for law in laws]
    sparse = [law_radius(top, graphs, gains, settings, law, model=m).rho for law, m in zip(laws, models)]
    assert sparse == pytest.approx(dense, rel=1e-8)
    local = [m._local[0] is not None for m in models]
    assert local == [network == "sensing and comms"] * 2


def test_local_flow_is_the_exact_exponential():
    """The per-follower flow between events equals expm of the whole generator (dense, independent) on
    an irregular graph with pins, distinct degrees and timestamped packets, on both laws."""
    from uuvsynth.certificate.network.model import LocalFlow, LoopModel, fleet_links
    from uuvsynth.lmi.laws import LAWS

    top = uuvsynth.io.config.parse_topology(
        {"followers": 7, "edges": [[1, 2], [2, 3], [3, 1], [3, 4], [4, 5], [5, 6], [6, 7], [2, 6]], "leader": [1, 5]},
        "irregular.yaml")
    graphs = topology_graphs(top)
    gains = slow_gains(uuvsynth.analyze(top).lambda0)
    z = np.random.default_rng(0).standard_normal((1, 3))
    for law in ("deso", "baseline"):
        m = LoopModel(tuple(graphs), fleet_links(graphs), gains, LAWS[law], True, True, extrapolate=True, noise=True)
        M = m.matrix(0)
        flow = LocalFlow.of(M, m.n, m.nx)
        assert flow is not None and flow.Ah is not None
        x = np.resize(z, (m.nz, 3))
        for tau in (0.01, 0.37):
            exact = expm(M * tau) @ x
            # both exponentials are backward stable: rounding grows with ‖M τ‖ (scaling and squaring)
            allowed = 100 * np.finfo(float).eps * (1 + np.abs(M).sum(axis=0).max() * tau) * np.abs(exact).max()
            assert np.abs(flow(tau, x) - exact).max() <= allowed


def test_random_order_schedule_is_undecided_not_an_error(realistic):
    top, graphs = realistic
    rnd = replace(top, schedule=replace(top.schedule, order="random"))
    cert = network_certificate(rnd, graphs, uuvsynth.design(top).synthesis.gains)
    assert cert.deso.rho is None and "random-order" in cert.deso.why and not cert.certified


@pytest.mark.parametrize("stable", [True, False])
def test_matrix_free_radius_agrees_with_dense(realistic, monkeypatch, stable):
    """The matrix-free path (ARPACK on the period map's action), forced onto the 4-follower realistic
    loop: the dense ρ_net within ARPACK's relative tolerance (ARNOLDI_TOL = 1e-6; 1e-5 allowed), on a
    stable and an unstable design, and only the stable one below 1 − ARNOLDI_MARGIN."""
    from uuvsynth.certificate.network import period as netperiod

    top, graphs = realistic
    gains = slow_gains(uuvsynth.analyze(top).lambda0) if stable else uuvsynth.design(top).synthesis.gains
    dense = law_radius(top, graphs, gains, top.verify)
    monkeypatch.setattr(netperiod, "DENSE_LIFTED", 0)
    free = law_radius(top, graphs, gains, top.verify, budget=60)
    assert dense.method == "dense" and free.method == "Arnoldi"
    assert free.rho == pytest.approx(dense.rho, rel=1e-5)
    assert free.stable is stable and dense.stable is stable


@pytest.mark.slow
def test_matrix_free_radius_finds_the_leading_pair_of_a_clustered_spectrum(monkeypatch):
    """A random geometric fleet has clustered leading eigenvalues in conjugate pairs (where ARPACK asked
    for one eigenvalue converged slowly, or to the second pair): the matrix-free ρ_net (the policy's cluster)
    agrees with eigvals of the same period map formed densely, to ARPACK's tolerance (ARNOLDI_TOL 1e-6)."""
    from scipy.spatial import cKDTree

    from uuvsynth.certificate.network import model as netmodel
    from uuvsynth.certificate.network import period as netperiod

    pts = np.random.default_rng(5).uniform(0, 1, (150, 2))
    pairs = cKDTree(pts).query_pairs(0.15, output_type="ndarray")
    top = uuvsynth.io.config.parse_topology(
        {"followers": 150, "edges": (pairs + 1).tolist(), "leader": list(range(1, 151, 10)),
         "verify": {"dt": 0.002, "sensing": {"rate": 10, "latency": 0.1}, "comms": {"rate": 5, "delay": 0.2}}},
        "rgg150.yaml")
    graphs = topology_graphs(top)
    gains = slow_gains(uuvsynth.analyze(top).lambda0)
    monkeypatch.setattr(netmodel, "DENSE_FLOW", 0)  # per-follower flows: cheap products
    free = law_radius(top, graphs, gains, top.verify, budget=120)
    monkeypatch.setattr(netperiod, "DENSE_LIFTED", 10**6)
    dense = law_radius(top, graphs, gains, top.verify)
    assert free.method == "Arnoldi" and dense.method == "dense" and free.size == dense.size > 1500
    assert free.rho == pytest.approx(dense.rho, rel=1e-5)


@pytest.mark.parametrize("size", [1, 2, 3, 4, 6])
def test_arpack_radius_of_small_maps(size):
    """Below ARPACK's minimum dimension the map is formed; at and above it ARPACK: both give max |eig|."""
    from uuvsynth.certificate.radius import arnoldi_radius

    A = np.random.default_rng(size).standard_normal((size, size))
    r = arnoldi_radius(lambda x: A @ x, size, v0=np.ones(size), budget=10.0)
    assert r.why == "" and r.rho == pytest.approx(np.max(np.abs(np.linalg.eigvals(A))), rel=1e-6)
