"""`uuvsynth verify` through CliRunner: exit codes 0/1/2/4, documents, gains files, outputs."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from helpers import CONFIGS, DATA

SHORT = str(DATA / "short_fixed.yaml")



@pytest.mark.slow
def test_verify_json_document(cli):
    r = cli("verify", SHORT, "--json")
    assert r.exit_code == 0, r.stdout + r.stderr
    doc = json.loads(r.stdout)
    assert doc["passed"] is True and doc["failures"] == []
    assert doc["thresholds"] == {"e_p": 0.05, "e_v": 0.05, "e_d": 0.1, "baseline_ratio": 5,
                                 "saturation_fraction": None}
    assert set(doc["models"]) == {"linear", "nonlinear"}
    lin, non = doc["models"]["linear"], doc["models"]["nonlinear"]
    assert set(lin["deso"]) == {"e_p", "e_v", "e_d", "settling_time", "peak_u", "min_distance", "saturation_fraction"}
    assert set(lin) == {"deso", "baseline", "baseline_ratio"} and lin["baseline_ratio"] >= 5
    assert len(non["deso"]["peak_tau"]) == 5 and non["deso"]["tau_limits"] is None
    assert non["deso"]["saturation_fraction"] == 0.0  # unlimited thrust never saturates
    imp = doc["impairments"]
    assert imp["idealised"] is True and imp["actuators"]["limits"] is None and imp["sensing"]["rate"] is None
    assert doc["gains"] == {"source": "designed from the topology", "certified": True}


@pytest.mark.slow
def test_verify_text_and_no_baseline(cli):
    r = cli("verify", SHORT, "--model", "linear", "--no-baseline")
    assert r.exit_code == 0
    assert r.stdout.strip().endswith("PASSED") and "baseline" not in r.stdout.split("evidence")[1]


@pytest.mark.slow
def test_verify_with_a_gains_file_and_a_foreign_one(tmp_path, cli):
    gains = tmp_path / "g.yaml"
    assert cli("design", SHORT, "-o", gains).exit_code == 0
    r = cli("verify", SHORT, "--gains", gains, "--model", "linear", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["gains"]["source"] == f"from {gains}"
    other = tmp_path / "other.yaml"
    assert cli("design", CONFIGS / "paper_fixed.yaml", "-o", other).exit_code == 0
    r = cli("verify", SHORT, "--gains", other, "--model", "linear")
    assert r.exit_code == 2
    assert "topology.sha256: the gains were designed for another version of the topology" in r.stderr
    r = cli("verify", SHORT, "--gains", tmp_path / "missing.yaml")
    assert r.exit_code == 2 and "file not found" in r.stderr


@pytest.mark.slow
def test_failed_check_is_exit_1(cli):
    r = cli("verify", SHORT, "--model", "nonlinear", "--uncertainty", "10", "--no-baseline")
    assert r.exit_code == 1
    assert "failed: nonlinear: DESO e_p" in r.stdout and r.stdout.strip().endswith("FAILED")


@pytest.mark.slow
def test_pitch_singularity_is_exit_4_and_writes_nothing(tmp_path, cli):
    out = tmp_path / "run.npz"
    r = cli("verify", DATA / "pitch_singularity.yaml", "--save", out)
    assert r.exit_code == 4
    assert "pitch reached" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_bad_options_are_exit_2(cli):
    r = cli("verify", CONFIGS / "paper_switching.yaml", "--dt", "0.3", "--model", "linear")
    assert r.exit_code == 2 and "not a whole number of time steps" in r.stderr
    r = cli("verify", SHORT, "--duration", "-1")
    assert r.exit_code == 2 and r.stderr.strip() == "uuvsynth: error: command line: --duration: must be > 0, got -1.0"
    r = cli("verify", CONFIGS / "example1.yaml")
    assert r.exit_code == 2 and "not reachable" in r.stderr


def test_save_writes_every_trajectory(tmp_path, cli):
    out = tmp_path / "run.npz"
    r = cli("verify", SHORT, "--model", "linear", "--duration", "1", "--save", out)
    assert r.exit_code in (0, 1)  # a 1 s run need not meet the thresholds; the file is the point
    with np.load(out) as z:
        assert {"linear_deso_t", "linear_deso_x_hat", "linear_baseline_p", "followers", "mode_names"} <= set(z.files)
        assert z["linear_deso_p"].shape == (z["linear_deso_t"].size, 4, 5)
        assert "linear_baseline_x_hat" not in z.files


@pytest.mark.slow
def test_plots_are_written(tmp_path, cli):
    pytest.importorskip("matplotlib", reason="the plot extra is not installed")
    out = tmp_path / "plots"
    r = cli("verify", CONFIGS / "paper_switching.yaml", "--duration", "2", "--plots", out)
    assert r.exit_code in (0, 1)
    names = {p.name for p in out.iterdir()}
    assert {"linear_positions.png", "nonlinear_velocities.png", "nonlinear_disturbance_F1.png",
            "tracking_error.png", "modes.png", "dwell_map.png", "nonlinear_forces.png"} <= names
    assert "linear_forces.png" not in names  # the double integrator has no generalised force
    assert all((out / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in names)


def test_plots_without_matplotlib_is_a_clear_error(tmp_path, monkeypatch, cli):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import fails as if not installed
    r = cli("verify", SHORT, "--plots", tmp_path / "p")
    assert r.exit_code == 2
    assert r.stderr.strip() == "uuvsynth: error: --plots needs matplotlib: pip install 'uuvsynth[plot]'"


@pytest.mark.slow
def test_impairment_flags_override_the_file_and_are_reported(cli):
    r = cli("verify", SHORT, "--model", "linear", "--no-baseline", "--duration", "2", "--sensing-rate", "10",
            "--noise", "0.02", "--delay", "0.1", "--json")
    assert r.exit_code in (0, 1), r.stderr
    imp = json.loads(r.stdout)["impairments"]
    assert imp["idealised"] is False
    assert imp["sensing"] == {"rate": 10.0, "noise": 0.02, "angle_noise": 0.0, "latency": 0.0}
    assert imp["comms"] == {"rate": None, "delay": 0.1, "loss": 0.0}
    r = cli("verify", SHORT, "--model", "nonlinear", "--no-baseline", "--duration", "1", "--actuators", "remus100")
    line = next(x for x in r.stdout.splitlines() if "impairments:" in x)
    assert "REMUS 100 preset" in line and "|τ| ≤ [66.6, 2.01, 2.81, 2.25, 1.61]" in line
    assert "against ±[66.6, 2.01, 2.81, 2.25, 1.61]" in r.stdout


def test_idealised_runs_say_so(cli):
    r = cli("verify", SHORT, "--model", "linear", "--no-baseline", "--duration", "1")
    assert "  idealised: continuous noise-free sensing, no delay, unlimited thrust" in r.stdout.splitlines()


def test_actuators_none_removes_the_file_limits(cli):
    r = cli("verify", CONFIGS / "paper_switching_remus100.yaml", "--model", "linear", "--duration", "1",
            "--actuators", "none", "--json")
    imp = json.loads(r.stdout)["impairments"]
    assert imp["actuators"]["limits"] is None and imp["actuators"]["accel_limit"] is None
    assert imp["sensing"]["rate"] == 10  # the rest of the file's network stays


@pytest.mark.parametrize("args,message", [
    (["--noise", "-0.1", "--sensing-rate", "10"], "command line: --noise: must be >= 0, got -0.1"),
    (["--sensing-rate", "-5"], "command line: --sensing-rate: must be > 0, got -5.0"),
    (["--loss", "1.5"], "command line: --loss: must be in [0, 1) (a probability per packet), got 1.5"),
    (["--delay", "-1"], "command line: --delay: must be >= 0, got -1.0"),
    (["--noise", "0.05"], "command line: --noise: noise is drawn once per sample"),
    (["--actuators", "remus600"], "Invalid value for '--actuators'"),
    (["--noise", "abc"], "Invalid value for '--noise'"),
])
def test_bad_impairment_options_are_one_line_exit_2(args, message, cli):
    r = cli("verify", SHORT, *args)
    assert r.exit_code == 2, r.stdout
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err
