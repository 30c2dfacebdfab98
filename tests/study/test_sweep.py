"""Parameter sweeps (uuvsynth.study.sweep): sweep files, seeded samples, resumable stores, workers, the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from uuvsynth.report.sweeps import results_csv
from uuvsynth.study.sweep import evaluate, load_sweep, run_sweep

from helpers import quick


def write_sweep(tmp_path, body: str) -> Path:
    top = tmp_path / "top.yaml"
    top.write_text(yaml.safe_dump(quick()))
    path = tmp_path / "sweep.yaml"
    path.write_text(f"schema: uuvsynth/sweep/1\ntopology: top.yaml\n{body}")
    return path


GRID = ("runs: 2\ngrid:\n  design.observer_decay: [1.0, 2.0]\n  verify.sensing.noise: [0.0, 0.02]\n"
        "set: {verify.sensing.rate: 20}\n")


@pytest.mark.parametrize("body, where", [
    ("grid: {design.observr_decay: [1, 2]}\n",
     "grid.design.observr_decay: unknown key 'design.observr_decay'; did you mean 'design.observer_decay'"),
    ("grid: {}\n", "grid: empty"),
    ("grid: {design.gamma: []}\n", "grid.design.gamma: expected a non-empty list"),
    ("grid: {design.gamma: [1, fast]}\n", "grid.design.gamma[1]: the topology file rejects it"),
    ("grid: {verify.comms.loss: [1.5]}\n", "grid.verify.comms.loss[0]"),
    ("runs: 0\ngrid: {design.gamma: [1]}\n", "runs"),
    ("grdi: {design.gamma: [1]}\n", "did you mean 'grid'"),
    ("random: {count: 3, axes: {design.gamma: [2, 1]}}\n", "random.axes.design.gamma: need low < high"),
])
def test_bad_sweep_files_exit_2_in_one_line(tmp_path, body, where, cli):
    path = write_sweep(tmp_path, body)
    result = cli("sweep", path, "-o", tmp_path / "out", "--workers", "1")
    assert result.exit_code == 2, result.output
    err = result.stderr.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and where in err, err
    assert not (tmp_path / "out").exists()


def test_point_failing_design_is_a_row_with_its_reason(tmp_path):
    s = load_sweep(write_sweep(tmp_path, "grid:\n  design.observer_decay: [1.0, 1.0e6]\n"))
    rows = [evaluate(s.document, s.topology, p, 1) for p in s.points]
    assert rows[0]["certified"] and rows[0]["pass_rate"] is not None
    assert rows[1]["certified"] is False and rows[1]["reason"] and rows[1]["pass_rate"] is None


@pytest.mark.slow
def test_random_sample_is_seeded_and_within_bounds(tmp_path):
    body = ("random: {count: 50, seed: 4, axes: {design.observer_decay: {log: [0.1, 10]}, "
            "verify.sensing.noise: [0, 0.1]}}\nset: {verify.sensing.rate: 10}\n")
    a, b = (load_sweep(write_sweep(tmp_path, body)) for _ in range(2))
    assert a.points == b.points
    od = np.array([p["design.observer_decay"] for p in a.points])
    assert od.min() >= 0.1 and od.max() <= 10 and (np.log10(od) < 0).sum() > 10  # log-uniform: both decades


@pytest.mark.slow
def test_resume_computes_only_missing_points(tmp_path):
    s = load_sweep(write_sweep(tmp_path, GRID))
    out = tmp_path / "out"
    first = run_sweep(s, out, workers=1)
    assert (first.computed, first.reused) == (4, 0)
    store = sorted((out / "store").iterdir())
    store[2].unlink()
    again = run_sweep(s, out, workers=1)
    assert (again.computed, again.reused) == (1, 3)
    assert results_csv(again) == results_csv(first)


@pytest.mark.slow
def test_one_and_two_workers_give_identical_csv(tmp_path):
    pytest.importorskip("distributed", reason="the sweep extra (dask[distributed]) is not installed")
    s = load_sweep(write_sweep(tmp_path, GRID))
    one = run_sweep(s, tmp_path / "one", workers=1)
    two = run_sweep(s, tmp_path / "two", workers=2)
    assert two.computed == 4 and results_csv(one) == results_csv(two)


@pytest.mark.slow
def test_sweep_cli_writes_results(tmp_path, cli):
    path = write_sweep(tmp_path, GRID)
    result = cli("sweep", path, "-o", tmp_path / "out", "--workers", "1")
    assert result.exit_code == 0, result.output
    csv_lines = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 5 and csv_lines[0].startswith("index,design.observer_decay,verify.sensing.noise,certified")
    assert yaml.safe_load((tmp_path / "out" / "results.json").read_text())["points"] == 4
    pytest.importorskip("matplotlib", reason="the heat map needs the plot extra")
    assert (tmp_path / "out" / "heatmap.png").read_bytes()[:4] == b"\x89PNG"
