"""Monte-Carlo verify (uuvsynth.study.montecarlo): statistics, seeds and streams, exit codes, the worst run."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml

from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.sim.simulation import mode_signal
from uuvsynth.study.design import design
from uuvsynth.study.montecarlo import MonteCarlo, RunOutcome, monte_carlo, wilson

from helpers import CONFIGS, QUICK, quick, run_once


@pytest.mark.parametrize("k, n, low, high", [
    # Published values (Newcombe 1998, Table I; Brown, Cai & DasGupta 2001): 95 % Wilson intervals
    (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (5, 10, 0.2366, 0.7634), (81, 263, 0.2553, 0.3662),
])
def test_wilson_interval_known_values(k, n, low, high):
    lo, hi = wilson(k, n)
    assert lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


def test_exit_code_follows_min_pass_rate():
    outcome = lambda seed, ok: RunOutcome(seed, ok, 0.1, 0.1, 0.1, None, 1.0, ())  # noqa: E731
    runs = tuple(outcome(s, s % 4 != 0) for s in range(8))  # 6 of 8 pass
    assert MonteCarlo(runs, 0.75, "").exit_code == 0
    assert MonteCarlo(runs, 0.76, "").exit_code == 1
    assert MonteCarlo(runs, 1.0, "").worst.seed in (0, 4)  # a failed run, not a passing one


@pytest.mark.slow
def test_cli_runs_exit_code_and_json(tmp_path, cli):
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(quick(thresholds={"e_p": 1e-9})))  # every run fails
    fails = cli("verify", path, "--runs", "3", "--json")
    assert fails.exit_code == 1, fails.output
    doc = yaml.safe_load(fails.stdout)["monte_carlo"]
    assert doc["runs"] == 3 and doc["passed"] == 0 and doc["ci95"] == pytest.approx(list(wilson(0, 3)))
    assert [r["seed"] for r in doc["realisations"]] == [0, 1, 2]
    path.write_text(yaml.safe_dump(quick(thresholds={"e_p": 1e-9}, min_pass_rate=0.0)))
    assert cli("verify", path, "--runs", "3").exit_code == 0
    bad = cli("verify", path, "--runs", "0")
    assert bad.exit_code == 2 and "--runs" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_realisation_k_is_seed_s_plus_k_and_replays_exactly():
    top = parse_topology(quick(seed=7, sensing={"rate": 20, "noise": 0.02}), "q.yaml")
    gains = design(top).synthesis.gains
    mc = monte_carlo(top, gains, runs=3)
    assert [o.seed for o in mc.outcomes] == [7, 8, 9]
    again = run_once(top, gains, replace(top.verify, seed=8), 8)
    assert again == mc.outcomes[1]
    assert len({o.e_p for o in mc.outcomes}) == 3  # different noise, different errors


@pytest.mark.slow
def test_uncertainty_range_is_drawn_per_run_on_its_own_stream():
    s = parse_topology(quick(uncertainty=[0.5, 1.5]), "q.yaml").verify
    draws = [s.realisation(k).uncertainty for k in range(200)]
    assert all(0.5 <= u <= 1.5 for u in draws) and len(set(draws)) == 200
    assert abs(np.mean(draws) - 1.0) < 4 * (1 / np.sqrt(12)) / np.sqrt(200)  # 4 sd of the uniform mean
    # the draw uses its own stream: on the double integrator (which has no C, D, g) a range changes
    # nothing else — same initial positions, same noise, same errors
    ranged = parse_topology(quick(uncertainty=[0.5, 1.5], sensing={"rate": 20, "noise": 0.02}), "q.yaml")
    fixed = parse_topology(quick(sensing={"rate": 20, "noise": 0.02}), "q.yaml")
    gains = design(fixed).synthesis.gains
    a, b = run_once(ranged, gains, ranged.verify, 5), run_once(fixed, gains, fixed.verify, 5)
    assert a.uncertainty != 1.0 and (a.e_p, a.e_v, a.e_d) == (b.e_p, b.e_v, b.e_d)
    assert parse_topology(quick(uncertainty=1.0), "q.yaml").verify.realisation(3).uncertainty == 1.0


@pytest.mark.slow
def test_random_order_runs_see_different_orders():
    top = load_topology(CONFIGS / "relay_switching.yaml")
    random = replace(top, schedule=replace(top.schedule, order="random"))
    signals = {mode_signal(random, 20_000, 1e-3, seed).tobytes() for seed in range(5)}
    assert len(signals) == 5
    gains = design(random).synthesis.gains
    mc = monte_carlo(random, gains, replace(random.verify, **QUICK), runs=2)
    assert "statistical evidence over 2 realisations" in mc.evidence


@pytest.mark.slow
def test_runs_that_break_down_fail_without_ending_the_study(tmp_path):
    """Gains with the wrong sign diverge (non-finite state): each such run is a failed realisation,
    the study still reports and exits 1 (not 4, the code of a single broken-down verify)."""
    top = parse_topology(quick(duration=6.0), "q.yaml")
    good = design(top).synthesis.gains
    bad = replace(good, K_s=-50 * good.K_s)
    mc = monte_carlo(top, bad, runs=2)
    assert mc.passed == 0 and mc.table is None and mc.exit_code == 1
    assert all(o.e_p == float("inf") and "non-finite" in o.failures[0] for o in mc.outcomes)
    from uuvsynth.report.verification import monte_carlo_text, monte_carlo_verification_document

    assert "seed 0: " in monte_carlo_text(mc, top, "test", False)
    assert monte_carlo_verification_document(mc, "test", False)["monte_carlo"]["passed"] == 0


@pytest.mark.slow
def test_the_table_is_the_worst_run_kept_not_replayed():
    top = parse_topology(quick(sensing={"rate": 20, "noise": 0.05}, thresholds={"e_p": 1e-9}), "q.yaml")
    gains = design(top).synthesis.gains
    mc = monte_carlo(top, gains, runs=3)
    worst = mc.worst
    assert mc.table.settings.seed == worst.seed
    assert max(m.deso.e_p for m in mc.table.models) == worst.e_p == max(o.e_p for o in mc.outcomes)


def test_quantiles_match_numpy_and_keep_infinities():
    from uuvsynth.study.montecarlo import _quantile

    rng = np.random.default_rng(0)
    for n in (1, 2, 7, 20, 201):
        x = np.sort(rng.exponential(size=n))
        for q in (0.5, 0.95):
            assert _quantile(x, q) == pytest.approx(np.quantile(x, q), rel=1e-15)
    inf = float("inf")
    assert _quantile(np.array([1.0, inf]), 0.5) == inf and _quantile(np.array([inf, inf]), 0.95) == inf
    assert _quantile(np.array([1.0, 2.0, inf]), 0.5) == 2.0
