"""Uncertifiable switching schedules are decided fast and honestly: the hint's dwell-time search
keeps to its budget and says when it was cut short, many unreached components are summarised, and
Arnoldi's early stop on a verified eigenpair above 1 never certifies (issue 15, item 5)."""

from __future__ import annotations

import numpy as np
import pytest

from uuvsynth.certificate import checks as certificate
from uuvsynth.certificate import periodic, radius
from uuvsynth.certificate.checks import HINT_COMPONENTS, dwell_hint
from uuvsynth.graph.spectra import analyze
from uuvsynth.io.config import parse_topology
from uuvsynth.study.design import design


def grid_dropout(rows: int, cols: int, dwell: float, seed: int = 0, dropout: float = 0.4):
    """A grid whose two dropout modes leave components unpinned: uncertifiable at some dwells."""
    doc = {"followers": rows * cols, "generate": {
        "graph": "grid", "rows": rows, "cols": cols, "seed": seed, "pins": {"every": 20, "reach_all": True},
        "modes": {"count": 2, "dropout": dropout, "dwell": dwell, "order": "cyclic"}}}
    return parse_topology(doc, "grid.yaml")


# Two followers per pair, ``pairs`` pairs: in A the leader pins the first of each pair and the
# second hears nobody; in B the pairs are linked, in a line, and nobody is pinned (A7.4 scaled up).
def ladder(pairs: int, dwell: float = 0.5):
    n = 2 * pairs
    line = [[k, k + 1] for k in range(1, n)]
    doc = {"followers": n, "modes": {"A": {"leader": list(range(1, n, 2))}, "B": {"edges": line}},
           "schedule": {"sequence": ["A", "B"], "dwell": dwell, "order": "cyclic"}}
    return parse_topology(doc, "ladder.yaml")


class FakeClock:
    """``time.perf_counter`` that advances one second per call: a budget becomes a call count."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        self.t += 1.0
        return self.t


def test_coarse_to_fine_order_covers_the_grid_at_every_prefix():
    order = periodic._coarse_to_fine(200)
    assert sorted(order) == list(range(200))
    for k in (1, 2, 3, 7, 15, 31, 63):  # the middle first, then halving strides: gaps shrink evenly
        assert widest_gap(order[:k], 200) <= 2 * 199 / (k + 1)


def widest_gap(indices, count: int) -> int:
    """The widest stretch of ``0..count-1`` without an index, the ends included."""
    return int(np.diff(np.r_[0, np.sort(indices), count - 1]).max())


@pytest.mark.slow
def test_dwell_search_stops_at_its_budget_and_says_it_was_cut_short(counterexample, monkeypatch):
    d = design(counterexample)
    a, syn = d.analysis, d.synthesis
    grid = np.linspace(0.05, 4.0, 160)
    full = periodic.dwell_map(a, syn.L_s, syn.K_s, grid)
    assert full.complete and full.dwell.size == 160
    monkeypatch.setattr(periodic.time, "perf_counter", FakeClock())
    # The first dwell is always evaluated; each later one reads the clock once and is evaluated
    # while the elapsed time is within the budget: elapsed 1..5 s, so five more.
    cut = periodic.dwell_map(a, syn.L_s, syn.K_s, grid, budget=5.0)
    assert not cut.complete and cut.requested == 160 and cut.dwell.size == 6
    k = np.searchsorted(grid, cut.dwell)
    assert widest_gap(k, 160) <= 2 * 159 / (6 + 1)  # coarse, not short
    np.testing.assert_array_equal(cut.rho_obs, full.rho_obs[k])  # the same points, the same values
    text = dwell_hint(a, syn, budget=5.0)
    assert "cut short by its 5 s budget after 6 of 200 dwell times" in text


@pytest.mark.slow
def test_dwell_search_within_budget_is_complete(counterexample):
    d = design(counterexample)
    text = dwell_hint(d.analysis, d.synthesis, budget=600.0)
    assert "cut short" not in text and "stable common dwell times" in text


def test_hint_summarises_many_unreached_components():
    top = ladder(12)
    a = analyze(top)
    mode_a = next(m for m in a.modes if m.name == "A")
    unpinned = [c for c in mode_a.components if not c.pinned]
    assert len(unpinned) == 12 > HINT_COMPONENTS
    line = certificate._unreached(mode_a)
    assert line.startswith("in A 12 components of 12 followers, the largest {")
    assert line.count("{") == 3  # the largest and two examples, not twelve
    few = certificate._unreached(next(m for m in analyze(ladder(2)).modes if m.name == "A"))
    assert few == "in A {2}, {4}"  # a handful are all named


@pytest.mark.slow
def test_verified_pair_above_one_on_a_normal_matrix():
    """ρ = 1.1 is found with its residual; ρ just below 1 (and just above, inside the margin) is not."""
    rng = np.random.default_rng(4)
    Q = np.linalg.qr(rng.standard_normal((300, 300)))[0]
    for top, expect in ((1.1, True), (1 - 1e-3, False), (1 + 0.5 * radius.ARNOLDI_MARGIN, False)):
        lam = np.r_[top, rng.uniform(-0.9, 0.9, 299)]
        Phi = Q @ np.diag(lam) @ Q.T
        found = radius.verified_above_one(lambda x, P=Phi: P @ x, 300, rng.standard_normal(300))
        assert (found is not None) == expect
        if found:
            mu, r = found
            # normal Φ: the r-pseudospectrum is the r-neighbourhood of the spectrum
            assert abs(mu - top) <= r + 1e-12 and r <= radius.ARNOLDI_TOL * mu


def arpack_never_converges(monkeypatch):
    from scipy.sparse.linalg import ArpackNoConvergence

    def never(*args, **kwargs):
        raise ArpackNoConvergence("forced", np.zeros(0), np.zeros((0, 0)))

    monkeypatch.setattr("scipy.sparse.linalg.eigs", never)
    monkeypatch.setattr(periodic, "DENSE_MONODROMY", 1)


def just_below_one(L_s, K_s) -> float:
    """A dwell of the 10-pair ladder where dense ρ_obs is in [0.995, 1): bisection on the crossing
    between 0.5 s (ρ ≈ 0.91) and 1 s (ρ ≈ 1.79)."""
    def rho(tau):
        return periodic.monodromy(analyze(ladder(10, tau)), L_s, K_s).rho_obs

    lo, hi = 0.5, 1.0
    assert rho(lo) < 1 < rho(hi)
    while not 0.995 <= rho(lo) < 1:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if rho(mid) < 1 else (lo, mid)
    return lo


@pytest.mark.slow
def test_early_stop_decides_only_above_one(monkeypatch):
    """With ARPACK made to fail, the verified early stop is all that decides: it reports the
    diverging dwell above 1, and leaves ρ just below
    1 unresolved — not certified, and never reported above 1."""
    d = design(ladder(10, 1.0))
    L_s, K_s = d.synthesis.L_s, d.synthesis.K_s
    near = just_below_one(L_s, K_s)
    dense = {tau: periodic.monodromy(analyze(ladder(10, tau)), L_s, K_s) for tau in (1.0, near)}
    arpack_never_converges(monkeypatch)
    above = periodic.monodromy(analyze(ladder(10, 1.0)), L_s, K_s)
    assert "stopped early" in above.description and above.rho_obs > 1 and dense[1.0].rho_obs > 1
    # 60 unknowns: the probe's Krylov space is all of it, so its Ritz value is dense ρ to rounding
    assert above.rho_obs == pytest.approx(dense[1.0].rho_obs, rel=10 * radius.ARNOLDI_TOL)
    below = periodic.monodromy(analyze(ladder(10, near)), L_s, K_s)
    assert dense[near].rho_obs < 1 and below.rho_obs is None
    assert not below.obs.stable  # not certified


@pytest.mark.slow
def test_unresolved_arnoldi_is_not_certified(monkeypatch):
    """ARPACK that cannot converge (forced) and no verified pair above 1: ρ not resolved, not certified, and
    the reason says so in words (never a NaN)."""
    arpack_never_converges(monkeypatch)
    d = design(ladder(10, 0.5))  # dense ρ_obs ≈ 0.91: certifiable, but not without a converged ρ
    assert d.certificate.monodromy.rho_obs is None and not d.certificate.certified
    assert any("not resolved after" in r and "nan" not in r for r in d.certificate.reasons)


@pytest.mark.slow
def test_modal_monodromy_equals_dense_on_an_uncertifiable_200_follower_schedule(monkeypatch):
    top = grid_dropout(10, 20, dwell=1.0)
    a = analyze(top)
    L_s, K_s = np.array([50.027, 201.31, 270.12]), np.array([-6.4304, -9.9311])
    dense = periodic.monodromy(a, L_s, K_s)
    monkeypatch.setattr(periodic, "DENSE_MONODROMY", 1)
    modal = periodic.monodromy(a, L_s, K_s)
    assert dense.method == "dense" and modal.method.startswith("modal Arnoldi")
    assert dense.rho_obs > 1
    for x, y in ((dense.rho_obs, modal.rho_obs), (dense.rho_ctl, modal.rho_ctl)):
        assert abs(x - y) <= 10 * radius.ARNOLDI_TOL * x  # ARPACK's requested accuracy, with room
