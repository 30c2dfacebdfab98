"""The command line (SPEC B3/B4): exit codes, output files and documents, through CliRunner."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import cvxpy as cp
import numpy as np
import pytest
import yaml

from helpers import CONFIGS, EXAMPLES

SWITCHING = str(CONFIGS / "paper_switching.yaml")
FIXED = str(CONFIGS / "paper_fixed.yaml")
COUNTER = str(EXAMPLES / "a74_counterexample.yaml")

def dense_rho_obs(path: str, L_s) -> float:
    """ρ(Φ_obs) of a cyclic schedule, independently (SPEC A7.4): the product of SciPy's expm of each mode's
    full observer error matrix I ⊗ A_s − H_σ ⊗ L_s C_s over its dwell."""
    import scipy.linalg as sla

    from uuvsynth.graph.topology import mode_graph
    from uuvsynth.io.config import load_topology

    top = load_topology(path)
    A, LC = np.diag([1.0, 1.0], 1), np.outer(L_s, [1.0, 0.0, 0.0])
    Phi = np.eye(3 * top.n_followers)
    for k, tau in zip(top.schedule.sequence, top.schedule.dwell):
        H = mode_graph(top.modes[k], top.n_followers).dense_H()
        Phi = sla.expm((np.kron(np.eye(top.n_followers), A) - np.kron(H, LC)) * tau) @ Phi
    return float(np.max(np.abs(np.linalg.eigvals(Phi))))


GAINS_KEYS = {"schema", "topology", "lambda0", "lambda0_mode", "modes", "design", "observer", "controller",
              "baseline", "certificate", "solver", "versions"}



@pytest.mark.slow
def test_design_writes_the_gains_file(tmp_path, cli):
    out = tmp_path / "g.yaml"
    r = cli("design", SWITCHING, "-o", out)
    assert r.exit_code == 0, r.output + r.stderr
    doc = yaml.safe_load(out.read_text())
    assert "CERTIFIED" in r.stdout and f"ρ_obs = {dense_rho_obs(SWITCHING, doc['observer']['L_s']):.4f}" in r.stdout
    assert GAINS_KEYS <= set(doc)
    assert doc["schema"] == "uuvsynth/gains/1"
    assert set(doc["topology"]) >= {"name", "sha256"} and doc["topology"]["name"] == "paper-switching"
    # λ̄ of SPEC B2: G1, a path of 4 pinned at one end, has the eigenvalues 2 − 2 cos((2k − 1)π/9)
    assert doc["lambda0"] == pytest.approx(2 - 2 * np.cos(np.pi / 9), rel=1e-12) and doc["lambda0_mode"] == "G1"
    assert set(doc["modes"]) == {"G1", "G2", "G3", "G4"}
    comp = doc["modes"]["G2"]["components"]
    assert {"nodes": ["F3"], "pinned": False, "eigenvalues": [0.0]} in comp
    assert set(doc["design"]) >= {"observer_decay", "controller_decay", "gamma", "objective", "formulation",
                                  "solver", "tolerance", "margin"}
    assert doc["design"]["margin"] == pytest.approx(10 * doc["design"]["tolerance"])
    assert np.shape(doc["observer"]["P"]) == (3, 3) and np.shape(doc["observer"]["L"]) == (15, 5)
    assert np.shape(doc["controller"]["X"]) == (2, 2) and np.shape(doc["controller"]["K"]) == (5, 10)
    assert len(doc["observer"]["L_s"]) == 3 and len(doc["controller"]["K_s"]) == 2
    assert np.shape(doc["baseline"]["K"]) == (5, 10)
    cert = doc["certificate"]
    assert cert["certified"] is True and cert["reasons"] == []
    assert all({"name", "value", "limit", "passed"} <= set(c) for c in cert["checks"])
    assert set(cert["monodromy"]) >= {"rho_obs", "rho_ctl", "period", "rate_obs", "rate_ctl"}
    assert set(doc["solver"]) >= {"name", "status", "iterations", "solve_time_s"}
    assert set(doc["versions"]) >= {"uuvsynth", "python", "numpy", "scipy", "cvxpy", "clarabel"}
    # L is L_s ⊗ I_5 in the state order [p(5); v(5); d(5)].
    np.testing.assert_allclose(np.array(doc["observer"]["L"]), np.kron(np.c_[doc["observer"]["L_s"]], np.eye(5)))


def test_design_json_prints_the_same_document(tmp_path, cli):
    out = tmp_path / "g.json"
    r = cli("design", FIXED, "-o", out, "--json")
    assert r.exit_code == 0
    printed, written = json.loads(r.stdout), json.loads(out.read_text())
    assert printed["observer"] == written["observer"] and printed["certificate"] == written["certificate"]
    assert printed["certificate"]["monodromy"] is None


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["--no-paper-strict", "--paper-strict"])
def test_design_full_formulation_certifies_the_paper(tmp_path, preset, cli):
    """Issue 15.4: this command exited 1 (observer LMI (80) residual 1.18e-07 against −5e-09)."""
    out = tmp_path / "g.yaml"
    r = cli("design", SWITCHING, "--formulation", "full", preset, "-o", out)
    assert r.exit_code == 0, r.output + r.stderr
    doc = yaml.safe_load(out.read_text())
    assert doc["design"]["formulation"] == "full" and doc["certificate"]["certified"] is True


def test_design_default_output_name(tmp_path, monkeypatch, cli):
    monkeypatch.chdir(tmp_path)
    assert cli("design", FIXED).exit_code == 0
    assert (tmp_path / "paper_fixed.gains.yaml").exists()


@pytest.mark.slow
def test_not_certified_is_written_with_reasons_and_exit_1(tmp_path, cli):
    out = tmp_path / "g.yaml"
    r = cli("design", COUNTER, "-o", out)
    assert r.exit_code == 1
    assert "NOT CERTIFIED" in r.stdout
    cert = yaml.safe_load(out.read_text())["certificate"]
    assert cert["certified"] is False and any("monodromy rho_obs" in x for x in cert["reasons"])


def test_overrides_reach_the_design(tmp_path, cli):
    out = tmp_path / "g.yaml"
    r = cli("design", SWITCHING, "-o", out, "--paper-strict", "--solver", "clarabel")
    assert r.exit_code == 0, r.stderr
    doc = yaml.safe_load(out.read_text())
    np.testing.assert_allclose(doc["observer"]["L_s"], [7.2232, 5.7930, 2.0360], rtol=5e-5)  # SPEC A6, paper-strict
    assert doc["design"]["paper_strict"] is True and doc["design"]["alpha_o"] == 0.0
    r = cli("design", SWITCHING, "-o", out, "--gamma", "-2")
    assert r.exit_code == 2 and r.stderr.strip() == "uuvsynth: error: command line: --gamma: must be > 0, got -2.0"


def test_solver_failure_is_exit_3_and_leaves_no_file(tmp_path, monkeypatch, cli):
    def infeasible(self, *a, **k):
        self._status = cp.INFEASIBLE

    monkeypatch.setattr(cp.Problem, "solve", infeasible)
    out = tmp_path / "g.yaml"
    r = cli("design", FIXED, "-o", out)
    assert r.exit_code == 3 and "infeasible" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_internal_error_is_one_line(monkeypatch, cli):
    import uuvsynth.cli.commands as commands
    import uuvsynth.study.design

    def boom(*a, **k):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(uuvsynth.study.design, "design", boom)
    monkeypatch.delenv("UUVSYNTH_DEBUG", raising=False)
    r = cli("design", FIXED, "-o", "/nonexistent-dir/g.yaml")
    assert r.exit_code == commands.EXIT_INTERNAL
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "kaboom" in r.stderr


def test_unwritable_output_is_exit_2(cli):
    r = cli("design", FIXED, "-o", "/nonexistent-dir/g.yaml")
    assert r.exit_code == 2 and "cannot write" in r.stderr


@pytest.mark.slow
def test_certify_exit_code_is_the_worst(tmp_path, cli):
    junit = tmp_path / "c.xml"
    r = cli("certify", SWITCHING, FIXED, COUNTER, CONFIGS / "example1.yaml", "--junit", junit)
    assert r.exit_code == 2
    lines = r.stdout.strip().splitlines()
    assert lines[0].startswith("PASS") and lines[2].startswith("FAIL") and lines[3].startswith("ERROR")
    assert lines[-1] == "4 files: 2 certified, 1 not certified, 1 errors"
    suite = ET.parse(junit).getroot()
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("4", "1", "1")
    assert len(suite.findall("testcase")) == 4
    assert cli("certify", SWITCHING, COUNTER).exit_code == 1
    assert cli("certify", SWITCHING, FIXED).exit_code == 0


@pytest.mark.slow
def test_certify_json(cli):
    r = cli("certify", SWITCHING, COUNTER, "--json")
    doc = json.loads(r.stdout)
    assert [d["certified"] for d in doc] == [True, False]
    assert [d["exit_code"] for d in doc] == [0, 1]
    assert set(doc[0]) == {"file", "certified", "exit_code", "reasons"}


def test_analyze_prints_spectrum_then_fails_for_example1(cli):
    r = cli("analyze", CONFIGS / "example1.yaml")
    assert r.exit_code == 2
    assert "spec(H) = [0, 0.381966, 2, 2.61803]" in r.stdout  # SPEC A1 Example 1: 0, (3 ∓ √5)/2, 2
    assert "followers 3, 4 are not reachable" in r.stderr


@pytest.mark.slow
def test_analyze_json_and_dwell_map(cli):
    r = cli("analyze", COUNTER, "--dwell-map", "--points", "50", "--json")
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    assert doc["assumption"]["holds"] is True
    m = doc["dwell_map"]
    assert len(m["dwell"]) == len(m["rho_obs"]) == len(m["rho_ctl"]) == 50
    assert m["stable"] and max(m["rho_obs"]) > 1
    r = cli("analyze", SWITCHING, "--dwell-map")
    assert r.exit_code == 0 and "stable dwell times:" in r.stdout


def test_dwell_map_needs_a_switching_set(cli):
    r = cli("analyze", FIXED, "--dwell-map")
    assert r.exit_code == 2 and "needs a switching set" in r.stderr


@pytest.mark.parametrize("command", ["design", "certify", "analyze", "verify", "whatif"])
def test_help_shows_an_example(command, cli):
    r = cli(command, "--help")
    assert r.exit_code == 0 and "Examples:" in r.stdout and f"uuvsynth {command} configs/" in r.stdout


@pytest.mark.slow
def test_python_dash_m(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "uuvsynth", "certify", FIXED], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("PASS")


def test_outputs_get_normal_permissions_and_devices_are_not_replaced(tmp_path, cli):
    import os
    import stat

    out = tmp_path / "g.yaml"
    mask = os.umask(0o022)
    try:
        assert cli("design", FIXED, "-o", out).exit_code == 0
    finally:
        os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o644  # not the 0600 of a temporary file
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    import threading

    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo, "rb").read()))
    reader.start()
    assert cli("design", FIXED, "-o", fifo).exit_code == 0
    reader.join(10)
    assert stat.S_ISFIFO(fifo.stat().st_mode) and got and got[0].startswith(b"schema: uuvsynth/gains/1")
