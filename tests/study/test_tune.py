"""Tuning (uuvsynth.study.tune): the tuned gains are certified and no worse than the default design."""

from __future__ import annotations

import pytest
import yaml

from uuvsynth.study.sweep import evaluate

from helpers import quick


@pytest.mark.slow
def test_tune_is_certified_and_no_worse_than_the_default(tmp_path, cli):
    top = tmp_path / "top.yaml"
    top.write_text(yaml.safe_dump(quick(sensing={"rate": 20, "noise": 0.02})))
    out = tmp_path / "tuned.gains.yaml"
    args = ["tune", str(top), "--runs", "2", "--budget", "4", "--workers", "1", "-o", str(out)]
    result = cli(*args)
    assert result.exit_code == 0, result.output
    gains = yaml.safe_load(out.read_text())
    best = gains["search"]["best"]
    default = evaluate(yaml.safe_load(top.read_text()), str(top), {}, 2)
    assert best["certified"] and best["e_p_p95"] <= default["e_p_p95"] + 1e-12
    assert gains["search"]["evaluated"] == 4 and gains["certificate"]["certified"]
    # a tuned gains file is a normal gains file for its topology
    check = cli("certify", "--gains", out, top)
    assert check.exit_code == 0, check.output

