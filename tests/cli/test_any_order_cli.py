"""`order: any` through the command line: the counterexample a user pastes is what the cyclic
certificate checks, the design for every order is written and re-certified from its numbers.

Reference values come from the cyclic certificate of the pasted schedule (an independent code path:
the monodromy of ``certificate.periodic``), not from a previous run.
"""

from __future__ import annotations

import json
import math

import pytest
import yaml

from helpers import EXAMPLES

PAPER_ANY = EXAMPLES / "any_order" / "paper_any.yaml"


def test_certify_refutes_with_a_counterexample_the_cyclic_certificate_confirms(tmp_path, cli):
    r = cli("certify", "--json", PAPER_ANY)
    assert r.exit_code == 1, r.output
    doc = json.loads(r.stdout)[0]
    observer = doc["any_order"]["systems"]["observer"]
    assert observer["verdict"] == "refuted" and observer["lower"] >= 0
    assert any("refuted" in reason for reason in doc["reasons"])
    # paste the worst signal as the file's schedule: the cyclic certificate reports the same ρ
    top = yaml.safe_load(PAPER_ANY.read_text())
    top["schedule"] = observer["worst_signal"]["schedule"]
    cyclic = tmp_path / "worst.yaml"
    cyclic.write_text(yaml.safe_dump(top))
    gains = tmp_path / "worst.gains.json"
    c = cli("design", cyclic, "-o", gains)
    assert c.exit_code == 1, c.output  # the default design diverges on it
    mono = json.loads(gains.read_text())["certificate"]["monodromy"]
    assert mono["rho_obs"] == pytest.approx(observer["worst_signal"]["rho"], rel=1e-8)
    assert math.log(mono["rho_obs"]) / mono["period"] == pytest.approx(observer["lower"], abs=1e-6)


def test_analyze_worst_order_prints_a_schedule_to_paste(cli):
    r = cli("analyze", PAPER_ANY, "--worst-order")
    assert r.exit_code == 0, r.output
    line = next(s for s in r.stdout.splitlines() if s.strip().startswith("schedule:"))
    schedule = yaml.safe_load(line.strip())["schedule"]
    assert schedule["order"] == "cyclic" and len(schedule["sequence"]) == len(schedule["dwell"])


@pytest.mark.slow
def test_design_for_any_order_writes_gains_that_certify_gains_confirms(tmp_path, cli):
    gains = tmp_path / "g.yaml"
    r = cli("design", EXAMPLES / "any_order" / "paper_any_designed.yaml", "-o", gains)
    assert r.exit_code == 0, r.output
    doc = yaml.safe_load(gains.read_text())
    assert doc["design"]["for_any_order"] and doc["certificate"]["certified"]
    systems = doc["certificate"]["any_order"]["systems"]
    assert all(systems[k]["upper"] < 0 for k in ("observer", "tracking"))
    # the same gains against the same set of signals, from the file's numbers alone
    c = cli("certify", "--json", "--gains", gains, PAPER_ANY)
    assert c.exit_code == 0, c.output
    again = json.loads(c.stdout)[0]["any_order"]["systems"]
    for k in ("observer", "tracking"):
        assert again[k]["verdict"] == "certified"
        assert again[k]["lower"] == pytest.approx(systems[k]["lower"], abs=1e-9)
    # verify flies a random admissible signal and, beside it, the worst signal found; both are reported
    designed = EXAMPLES / "any_order" / "paper_any_designed.yaml"
    v = cli("verify", designed, "--gains", gains, "--model", "linear", "--duration", "2", "--json")
    assert v.exit_code in (0, 1), v.output
    run = json.loads(v.stdout)
    worst = doc["certificate"]["any_order"]["systems"]
    assert run["worst_signal"]["schedule"] in [worst[k]["worst_signal"]["schedule"] for k in ("observer", "tracking")]
    assert run["passed"] == (not run["failures"]) and (run["worst_signal"]["passed"] or not run["passed"])
    m = cli("verify", designed, "--gains", gains, "--model", "linear", "--duration", "2", "--runs", "2", "--json")
    mc = json.loads(m.stdout)["monte_carlo"]
    assert mc["worst_signal"]["runs"] == 2 and mc["worst_signal"]["schedule"] == run["worst_signal"]["schedule"]
    assert m.exit_code == (0 if mc["pass_rate"] >= mc["min_pass_rate"] and mc["worst_signal"]["pass_rate"]
                           >= mc["min_pass_rate"] else 1)
