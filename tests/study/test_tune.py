"""Tuning (uuvsynth.study.tune): the tuned gains are certified, no worse than the default design, and
filtered by the network certificate when the file declares a network."""

from __future__ import annotations

import json

import pytest
import yaml

from uuvsynth.study.sweep import evaluate

from helpers import DATA, EXAMPLES, quick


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


@pytest.mark.slow
def test_tune_starts_from_the_network_design_and_filters_by_the_network_certificate(tmp_path, cli):
    out = tmp_path / "t.json"
    r = cli("tune", DATA / "for_network_small.yaml", "--runs", "1", "--budget", "2", "--workers", "1", "-o", out)
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    first, lmi = doc["search"]["candidates"]
    assert first["for_network"] and first["certified"]
    # The file's LMI design diverges on this network: the network certificate rejects it, whatever
    # its idealised certificate says.
    assert not lmi["certified"] and "network certificate" in lmi["reason"]
    assert doc["design"]["for_network"] and doc["search"]["best"]["for_network"]


@pytest.mark.slow
def test_tune_starts_from_the_any_order_design(tmp_path, cli):
    # the file's LMI design diverges on G2, G1, G2, … (the any-order certificate refutes it); the search's does not
    out = tmp_path / "t.json"
    r = cli("tune", EXAMPLES / "any_order" / "paper_any_designed.yaml", "--runs", "1", "--budget", "2",
            "--workers", "1", "-o", out)
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    first, lmi = doc["search"]["candidates"]
    assert first["for_any_order"] and first["certified"]
    assert not lmi["certified"] and "any-order" in lmi["reason"]
