"""The shipped networked configs: the realistic config passes on its network, REMUS 100 says why it cannot.

``configs/paper_switching_realistic.yaml`` designs its gains with ``design.for_network`` and ships the
result beside it (``paper_switching_realistic.gains.json``). Re-running the search costs minutes, so
these tests check the shipped file instead: that it belongs to the config as it is now, that its
search chose what its own record says is best, that an independent step-by-step computation of the
network's period map (``Brute``, tests/network_reference.py) certifies it, and that the config passes its
own verify with it.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import uuvsynth
from uuvsynth.graph.topology import topology_graphs
from uuvsynth.study.gains import load_gains
from uuvsynth.study.montecarlo import monte_carlo

from helpers import CONFIGS, EXAMPLES
from network_reference import Brute

REALISTIC = CONFIGS / "paper_switching_realistic.yaml"
GAINS = CONFIGS / "paper_switching_realistic.gains.json"
REMUS = EXAMPLES / "network_design" / "remus100.yaml"


@pytest.fixture(scope="module")
def shipped():
    top = uuvsynth.load_topology(REALISTIC)
    return top, topology_graphs(top), load_gains(GAINS, top)  # raises if the config changed since


def test_shipped_search_chose_its_best_certified_candidate():
    search = json.loads(GAINS.read_text())["search"]
    ok = [c for c in search["candidates"] if c["status"] in ("ok", "chosen")]
    chosen = search["chosen"]
    assert search["complete"], "the budget stopped the search: rerun it with a larger design.budget"
    assert chosen["predicted_e_p"] == min(c["predicted_e_p"] for c in ok)
    assert chosen["rho_net"] <= search["constraints"]["rho_net_max"]
    limit = search["constraints"]["peak_input_limit"]
    assert all(p <= lim for p, lim in zip(chosen["peak_input"], limit))


def test_shipped_gains_are_certified_for_the_network_by_an_independent_computation(shipped, cli):
    top, graphs, deployed = shipped
    s = top.verify
    brute = Brute(top, graphs, deployed.gains, s, "deso")
    rho = float(np.max(np.abs(np.linalg.eigvals(brute.monodromy()))))
    assert rho ** (s.duration / (brute.period * s.dt)) <= 0.01  # a 100-fold contraction over the run
    r = cli("certify", "--gains", GAINS, REALISTIC, "--json")
    assert r.exit_code == 0, r.output
    net = json.loads(r.stdout)[0]["network"]
    # The tool's ρ_net against the brute force, to the rounding of a 1000-step product (as test_netcert).
    assert net["certified"] and net["rho"] == pytest.approx(rho, rel=1e-7)


def test_shipped_realistic_config_passes_its_own_verify_on_the_linear_model(shipped):
    """Three seeded realisations of the file's scenario (noise, 5 % loss, current, thrust limits)."""
    top, graphs, deployed = shipped
    s = top.verify.__class__(**{**top.verify.__dict__, "model": "linear"})
    mc = monte_carlo(top, deployed.gains, s, runs=3, graphs=graphs)
    assert mc.pass_rate == 1.0, [o.failures for o in mc.outcomes]
    assert all(math.isfinite(o.e_p) and o.e_p <= top.verify.thresholds.e_p for o in mc.outcomes)


@pytest.mark.slow
def test_remus100_scenario_fails_and_names_the_fins(tmp_path, cli):
    """The same scenario on REMUS 100's fins: no gains the network keeps stable stay within the sway or
    heave authority — exit 1, one line, no gains file."""
    out = tmp_path / "g.json"
    r = cli("design", REMUS, "-o", out)
    assert r.exit_code == 1 and not out.exists()
    line = r.stderr.strip()
    assert "\n" not in line and "Traceback" not in r.output
    assert "peak input" in line and ("sway (Y" in line or "heave (Z" in line), line


@pytest.mark.slow
def test_design_reproduces_the_shipped_gains():
    """The search is deterministic: the file's design gives the shipped gains (to the rounding of a
    re-run on another machine: the LMI candidates' solver output, the pole family's closed forms)."""
    from uuvsynth.study.netdesign import design_for_network

    top = uuvsynth.load_topology(REALISTIC)
    d = design_for_network(top, budget=math.inf)
    shipped = json.loads(GAINS.read_text())
    assert d.chosen.params == pytest.approx({k: shipped["design"][k] for k in d.chosen.params}, rel=1e-12)
    assert np.allclose(d.gains.L_s, shipped["observer"]["L_s"], rtol=1e-12, atol=0)
    assert np.allclose(d.gains.K_s, shipped["controller"]["K_s"], rtol=1e-12, atol=0)
