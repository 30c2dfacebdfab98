"""Closed-loop verification (SPEC B4): the paper reproduced, and the ways a verification fails."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uuvsynth.errors import SimulationError
from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.io.scenario import DisturbanceTerm, Thresholds, VerifySettings, override_verify
from uuvsynth.study.design import design
from uuvsynth.study.verification import verify

from helpers import CONFIGS, DATA, TWO_MODE_COUNTEREXAMPLE


@pytest.fixture(scope="module")
def paper_run():
    """The paper scenario in full: 30 s, dt = 1 ms, both models, with the comparison law (≈ 15 s)."""
    top = load_topology(CONFIGS / "paper_switching.yaml")
    d = design(top)
    return top, verify(top, d.synthesis.gains)


@pytest.mark.slow
def test_paper_switching_passes_in_both_models(paper_run):
    top, v = paper_run
    assert v.passed, v.failures
    th = Thresholds()
    for r in v.models:
        assert r.deso.e_p <= th.e_p and r.deso.e_v <= th.e_v and r.deso.e_d <= th.e_d
        assert r.baseline_ratio >= 5.0  # the comparison law keeps a steady offset ≥ 5× larger
        assert r.baseline.e_p > 5 * th.e_p
    assert [r.model for r in v.models] == ["linear", "nonlinear"]
    assert v.models[1].deso.peak_tau is not None and len(v.models[1].deso.peak_tau) == 5


def _idealised(path) -> bool:
    s = load_topology(path).verify
    return s.sensing.ideal and s.comms.ideal


IDEALISED = [p for p in sorted(CONFIGS.glob("*.yaml"))  # the networked ones: tests/test_shipped_network.py
             if p.name != "example1.yaml" and _idealised(p)]


@pytest.mark.slow
@pytest.mark.parametrize("path", IDEALISED, ids=lambda p: p.name)
def test_every_idealised_shipped_config_passes_its_own_verify(path):
    """Linear model (equal to the matched 5-DOF vehicle, see test_simulate), default 30 s scenario."""
    top = load_topology(path)
    v = verify(top, design(top).synthesis.gains, override_verify(top.verify, model="linear"))
    assert v.passed, v.failures


@pytest.mark.slow
def test_realistic_config_fails_and_the_comparison_law_holds():
    """docs/verification.md, "Verifying for real vehicles": with held, late, lossy estimates the DESO drifts by
    metres while the law (101), which exchanges no estimates, holds its position."""
    top = load_topology(CONFIGS / "paper_switching_remus100.yaml")
    v = verify(top, design(top).synthesis.gains, override_verify(top.verify, model="linear", duration=60.0))
    assert not v.passed and v.exit_code == 1
    m = v.models[0]
    assert m.deso.e_p > top.verify.thresholds.e_p > m.baseline.e_p
    assert any(f.startswith("linear: DESO e_p") for f in v.failures)


@pytest.mark.slow
def test_paper_estimate_follows_the_step_at_15s(paper_run):
    _, v = paper_run
    tr = next(t for t in v.trajectories if t.model == "nonlinear" and t.law == "deso")
    e_d = tr.series.e_d
    just_after = (tr.t > 15.0) & (tr.t < 15.5)
    before = (tr.t > 13.0) & (tr.t < 15.0)
    late = tr.t > 25.0
    assert e_d[just_after].max() > 5 * e_d[before].mean()  # the step is felt ...
    assert e_d[late].mean() < 0.1 * e_d[just_after].max()  # ... and estimated away


@pytest.mark.slow
def test_rejected_schedule_fails_verify_because_errors_grow(counterexample):
    """ρ(Φ_obs) > 1: the estimation error grows at the monodromy's rate ln ρ / period.

    With a constant disturbance (ḣ = 0) the error at period boundaries is exactly e(kT) = Φ_obsᵏ e(0),
    so the fitted growth of ‖e‖ over many periods must match ln ρ (5 %; the dominant mode may rotate).
    """
    d = design(counterexample)
    assert not d.certificate.certified
    s = VerifySettings(model="linear", duration=30.0, dt=5e-3, baseline=False,
                       disturbance=(DisturbanceTerm("constant", (0.2, 0.15, 0.1, 0.02, 0.02)),))
    v = verify(counterexample, d.synthesis.gains, s, record=True)
    assert not v.passed and v.exit_code == 1
    tr = v.trajectories[0]
    e = np.sqrt(((tr.p - tr.x_hat[..., 0]) ** 2 + (tr.v - tr.x_hat[..., 1]) ** 2
                 + (tr.d - tr.x_hat[..., 2]) ** 2).sum(axis=(1, 2)))
    period = counterexample.schedule.period
    k = np.arange(10, 31)
    idx = [int(np.argmin(np.abs(tr.t - kk * period))) for kk in k]
    slope = np.polyfit(k, np.log(e[idx]), 1)[0]
    assert slope == pytest.approx(np.log(d.certificate.monodromy.rho_obs), rel=0.05)
    e_p = tr.series.e_p
    assert e_p[-1] > 10 * e_p[len(tr.t) // 3]


@pytest.mark.slow
def test_certified_dwell_of_the_same_set_converges():
    doc = {**TWO_MODE_COUNTEREXAMPLE, "schedule": {**TWO_MODE_COUNTEREXAMPLE["schedule"], "dwell": 0.65}}
    top = parse_topology(doc, "t.yaml")
    d = design(top)
    assert d.certificate.certified
    v = verify(top, d.synthesis.gains, VerifySettings(model="linear", duration=40.0, dt=5e-3, baseline=False,
                                                     disturbance="none"))
    e = v.trajectories[0].series.e_p
    assert e[-1] < 1e-2 * e[0]  # ρ is close to 1 at this dwell, so convergence is slow
    assert e[-len(e) // 4:].max() < e[: len(e) // 4].max()


@pytest.mark.slow
def test_large_mismatch_is_a_failed_check_not_a_crash():
    top = load_topology(DATA / "short_fixed.yaml")
    gains = design(top).synthesis.gains
    matched = verify(top, gains, override_verify(top.verify, model="nonlinear"))
    assert matched.passed, matched.failures
    v = verify(top, gains, override_verify(top.verify, model="nonlinear", uncertainty=10.0))
    assert not v.passed and v.exit_code == 1
    assert any(f.startswith("nonlinear: DESO e_p") for f in v.failures)


@pytest.mark.slow
def test_pitch_singularity_is_a_simulation_error():
    top = load_topology(DATA / "pitch_singularity.yaml")
    with pytest.raises(SimulationError, match=r"follower F\d: pitch reached 8\d\.\d° .*singular"):
        verify(top, design(top).synthesis.gains)


def test_random_order_is_labelled_statistical():
    top = load_topology(CONFIGS / "paper_switching.yaml")
    rnd = replace(top, schedule=replace(top.schedule, order="random"))
    v = verify(rnd, design(top).synthesis.gains, VerifySettings(model="linear", duration=2.0, baseline=False))
    assert "statistical evidence" in v.evidence


@pytest.mark.slow
def test_thresholds_from_the_file_are_used():
    top = load_topology(DATA / "short_fixed.yaml")
    strict = replace(top.verify, model="linear", thresholds=Thresholds(e_p=1e-9))
    v = verify(top, design(top).synthesis.gains, strict)
    assert not v.passed and v.failures == (f"linear: DESO e_p = {v.models[0].deso.e_p:.4g} m exceeds 1e-09 m",)


@pytest.mark.slow
def test_overcompensated_drag_diverges_and_says_so(recwarn):
    """True C, D, g at half the nominal: the linearisation adds negative quadratic damping and the
    state escapes in finite time. That is a simulation failure (non-finite state), not a pitch one."""
    top = load_topology(DATA / "short_fixed.yaml")
    s = override_verify(top.verify, model="nonlinear", uncertainty=0.5, duration=2.0, baseline=False)
    # Exit 4 only once RK4 at a step 4× smaller breaks down too (issue 15): the plant, not the step.
    diverged = r"the state became non-finite at t = 0\.\d+ s \(the closed loop diverged\) \(confirmed at a step of "
    with pytest.raises(SimulationError, match=diverged):
        verify(top, design(top).synthesis.gains, s)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
