"""design.for_network (uuvsynth.study.netdesign): gains certified for the declared network.

The chosen gains are re-certified here without the module under test: the network's period map by
the step-by-step simulation of tests/network_reference.py (``Brute``, written from the README, not from
netcert.py), the decay at every eigenvalue and the switching monodromy with dense NumPy/SciPy
eigenvalues and exponentials of the lifted error dynamics.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from scipy.linalg import expm

import uuvsynth
from uuvsynth.graph.topology import topology_graphs
from uuvsynth.io.scenario import ActuatorSettings
from uuvsynth.lmi.channel import A_0s, A_s, B_0s, C_s, Gains
from uuvsynth.sim.closedloop import Run
from uuvsynth.sim.simulation import simulate_runs
from uuvsynth.study.netdesign import design_for_network, pole_gains

from helpers import BAD, DATA
from network_reference import Brute

SMALL = DATA / "for_network_small.yaml"


@pytest.fixture(scope="module")
def small():
    top = uuvsynth.load_topology(SMALL)
    return top, topology_graphs(top), design_for_network(top, budget=math.inf)  # the budget must not bind here


def test_pole_placement_puts_the_poles_at_lambda0_and_stays_hurwitz_above():
    lam0 = 0.3
    g = pole_gains(0.2, 0.5, lam0)
    obs = np.linalg.eigvals(A_s - lam0 * np.outer(g.L_s, C_s[0]))
    ctl = np.linalg.eigvals(A_0s + lam0 * np.outer(B_0s[:, 0], g.K_s))
    # A triple root is perturbed by eps^(1/3) ≈ 6e-6 relative; a double one by eps^(1/2).
    assert np.allclose(obs, -0.2, atol=1e-4) and np.allclose(ctl, -0.5, atol=1e-6)
    for lam in lam0 * np.geomspace(1.0, 1e3, 50):  # Routh: monotone in λ (module docstring)
        assert np.linalg.eigvals(A_s - lam * np.outer(g.L_s, C_s[0])).real.max() < 0
        assert np.linalg.eigvals(A_0s + lam * np.outer(B_0s[:, 0], g.K_s)).real.max() < 0


def _lifted(H: np.ndarray, g: Gains) -> tuple[np.ndarray, np.ndarray]:
    """Error dynamics of the DESO and the tracking loop on one channel: I ⊗ A − H ⊗ L C, I ⊗ A0 + H ⊗ B K."""
    n = len(H)
    return (np.kron(np.eye(n), A_s) - np.kron(H, np.outer(g.L_s, C_s[0])),
            np.kron(np.eye(n), A_0s) + np.kron(H, np.outer(B_0s[:, 0], g.K_s)))


@pytest.mark.slow
def test_chosen_gains_are_certified_for_the_network_by_an_independent_computation(small):
    top, graphs, d = small
    assert d.chosen is not None and d.certificate.certified
    g, s = d.gains, top.verify
    # The network: the period map simulated step by step; its radius is the one reported, and small
    # enough for a 100-fold contraction over the run (relative 1e-7 as in test_netcert).
    brute = Brute(top, graphs, g, s, "deso")
    rho = float(np.max(np.abs(np.linalg.eigvals(brute.monodromy()))))
    assert rho == pytest.approx(d.chosen.rho, rel=1e-7)
    assert rho ** (s.duration / (brute.period * s.dt)) <= 0.01
    # Decay at every eigenvalue of every mode at least the recorded α (to the eigenvalue's rounding,
    # ~1e-6 for the triple roots of the pole family), and the switching monodromy inside the circle.
    Phi_o, Phi_c = np.eye(3 * top.n_followers), np.eye(2 * top.n_followers)
    for graph, dwell in zip(graphs, top.schedule.dwell):
        Ao, Ac = _lifted(graph.dense_H(), g)
        assert np.linalg.eigvals(Ao).real.max() <= -d.chosen.alpha_o + 1e-5
        assert np.linalg.eigvals(Ac).real.max() <= -d.chosen.alpha_c + 1e-5
        Phi_o, Phi_c = expm(Ao * dwell) @ Phi_o, expm(Ac * dwell) @ Phi_c
    assert np.abs(np.linalg.eigvals(Phi_o)).max() < 1 and np.abs(np.linalg.eigvals(Phi_c)).max() < 1


def _judged_no_better(n, c, rho_max) -> bool:
    """A neighbour ``n`` does not beat the chosen ``c``: by its objective, by the lower bound that pruned
    it (its noise RMS), or because it is outside the constraints."""
    if n.status == "ok":
        return n.objective >= c.objective
    if n.status == "pruned":
        return n.noise >= c.objective
    if n.status == "rho":
        return n.rho is None or n.rho > rho_max
    return n.status in ("peak", "not certified")


@pytest.mark.slow
@pytest.mark.parametrize("step", [math.sqrt(2), 2 ** 0.25], ids=["grid step", "refinement step"])
def test_chosen_point_is_at_least_as_good_as_every_neighbour(small, step):
    _, _, d = small
    c = d.chosen
    assert c.family == "poles"  # slow poles win on this network; the LMI family's are too fast
    by = {(round(x.params.get("observer_pole", -1), 9), round(x.params.get("controller_pole", -1), 9)): x
          for x in d.candidates if x.family == "poles"}
    a, b = c.params["observer_pole"], c.params["controller_pole"]
    neighbours = [(round(a * step ** i, 9), round(b * step ** j, 9)) for i in (-1, 0, 1) for j in (-1, 0, 1)
                  if (i, j) != (0, 0)]
    present = [by[k] for k in neighbours if k in by]
    # The refinement stops only where all 8 neighbours at its step were judged; a grid point may sit
    # on the grid's edge (or be off the grid after refinement, when it has no grid neighbours).
    assert len(present) == 8 or step != 2 ** 0.25
    assert all(_judged_no_better(n, c, d.rho_max) for n in present), [(n.params, n.status) for n in present]
    # And no candidate run within the constraints does better anywhere.
    assert all(x.objective >= c.objective for x in d.candidates if x.status == "ok")


@pytest.mark.slow
def test_peak_input_bound_holds_in_simulation(small):
    """50 seeds of the file's scenario on the linear model, actuators unlimited (the demanded input):
    the largest |u_k| over the runs' second halves stays within kσ + the noise-free run's peak. k is
    chosen so that one run in a hundred may pass it (union bound): 50 seeds pass it with probability
    ≥ 0.6 even if the union bound were tight; it is loose (the samples are correlated), and 3σ fails."""
    top, graphs, d = small
    s = top.verify
    settings = s.__class__(**{**s.__dict__, "actuators": ActuatorSettings()})
    runs = [Run("linear", "deso", seed=s.seed + k) for k in range(50)]
    trs = simulate_runs(top, graphs, d.gains, runs, settings=settings)
    half = trs[0].t >= trs[0].t[-1] / 2
    peak = np.max([np.abs(tr.u[half]).max(axis=(0, 1)) for tr in trs], axis=0)
    assert np.all(peak <= d.chosen.peak), (peak, d.chosen.peak)


@pytest.mark.slow
def test_cli_writes_the_search_and_certify_accepts_the_file(tmp_path, small, cli):
    out = tmp_path / "g.json"
    r = cli("design", SMALL, "-o", out, "--budget", "30")
    assert r.exit_code == 0, r.output
    assert "frontier (ρ_net → predicted e_p)" in r.stdout and "peak input" in r.stdout
    doc = json.loads(out.read_text())
    search = doc["search"]
    assert search["chosen"]["status"] == "chosen" and len(search["candidates"]) > 100
    assert doc["design"]["for_network"] is True
    c = cli("certify", "--gains", out, SMALL)
    assert c.exit_code == 0, c.output  # the recorded decay rates are achieved, the network certified


@pytest.mark.parametrize("name, key", [("design_for_network_without_network", "design.for_network"),
                                       ("design_budget_negative", "design.budget")])
def test_bad_inputs_exit_2_one_line(name, key, tmp_path, cli):
    out = tmp_path / "g.yaml"
    r = cli("design", BAD / f"{name}.yaml", "-o", out)
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1 and key in r.stderr
    assert "Traceback" not in r.output + r.stderr and not out.exists()


def test_negative_budget_option_exit_2(tmp_path, cli):
    r = cli("design", SMALL, "--budget", "-1", "-o", tmp_path / "g.yaml")
    assert r.exit_code == 2 and "--budget" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_no_certified_candidate_exits_1_naming_the_binding_constraint(tmp_path, cli):
    # Broadcasts at 0.5 Hz arriving 1.5 s late: no gain of the search keeps the loop stable.
    doc = uuvsynth.load_topology(SMALL)
    text = SMALL.read_text().replace("comms: {rate: 5, delay: 0.2, extrapolate: true}",
                                     "comms: {rate: 0.5, delay: 1.5}")
    assert text != SMALL.read_text() and doc is not None
    path = tmp_path / "slow.yaml"
    path.write_text(text)
    out = tmp_path / "g.yaml"
    r = cli("design", path, "-o", out)
    assert r.exit_code == 1, r.output
    assert len(r.stderr.strip().splitlines()) == 1 and "ρ_net" in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("actuators", [True, False], ids=["limits", "no limits"])
def test_a_budget_spent_before_any_run_says_so(actuators, tmp_path, cli):
    """Exit 1, one line naming the budget — not a peak-input reason nothing was measured for."""
    doc = yaml.safe_load(SMALL.read_text())
    if not actuators:
        doc["verify"].pop("actuators", None)
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = tmp_path / "g.json"
    r = cli("design", path, "--budget", "0", "-o", out)
    assert r.exit_code == 1 and not out.exists(), r.output
    line = r.stderr.strip()
    assert "\n" not in line and "budget" in line and "peak input" not in line and "Traceback" not in r.output


def test_for_network_with_a_hyper_period_over_the_limit_is_exit_2(tmp_path, cli):
    out = tmp_path / "g.json"
    r = cli("design", BAD / "comms_rate_hyperperiod.yaml", "--for-network", "-o", out)
    assert r.exit_code == 2 and not out.exists(), r.output
    line = r.stderr.strip()
    assert "\n" not in line and "verify.comms.rate" in line and "Traceback" not in r.output
