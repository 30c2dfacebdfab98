"""What breaks deployed gains (uuvsynth.study.whatif): single and double failures, cuts, redesign."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uuvsynth.certificate.recertify import Deployed, certify_gains
from uuvsynth.graph.kernel import component_labels
from uuvsynth.graph.topology import mode_graph
from uuvsynth.io.config import DesignSettings, load_topology, parse_topology
from uuvsynth.lmi.synthesis import synthesize
from uuvsynth.report.whatif import whatif_summary
from uuvsynth.study.design import design
from uuvsynth.study.failures import recertified_failures
from uuvsynth.study.whatif import (
    EVERY_FAILURE_LIMIT,
    SAME_LAMBDA0,
    _Cuts,
    failures_of,
    what_if,
    what_if_redesign,
    without,
)

from helpers import CONFIGS, EXAMPLES, line, ring, smallest_positive


def gains_for(lam0: float, alpha_o=1.0, alpha_c=0.25) -> Deployed:
    syn = synthesize(lam0, DesignSettings(observer_decay=alpha_o, controller_decay=alpha_c))
    return Deployed(syn.gains, alpha_o, alpha_c, "test")


def test_every_link_loss_of_a_line_disconnects(cli):
    top = line(5)
    w = what_if(top, gains_for(0.05))
    links = [r for r in w.singles if r.failures[0].kind == "link"]
    assert len(links) == 4 and all(r.unreachable and not r.certified for r in links)
    # losing the link k–(k+1) cuts off every follower beyond it
    cut = {r.failures[0].nodes: r.unreachable for r in links}
    assert cut[("2", "3")] == ("3", "4", "5")
    assert not w.secure and w.exit_code == 1
    r = cli("whatif", CONFIGS / "paper_fixed.yaml")
    assert r.exit_code == 1 and r.stdout.strip().splitlines()[-1].startswith("N-1 NOT secure: 7/8 single failures")


def test_no_link_loss_of_a_ring_disconnects_and_margin_gains_are_n1_secure():
    """Two pins opposite each other; gains designed for the smallest λ0 any single loss leaves."""
    top = ring(8, [1, 5])
    worst = min(smallest_positive(without(top, (f,))) for f in failures_of(top))
    w = what_if(top, gains_for(worst * 0.999))
    assert all(not r.unreachable for r in w.singles)
    assert w.secure and w.exit_code == 0
    n = len(w.singles)
    assert n == 8 + 2 + 8
    assert whatif_summary(w) == f"N-1 secure: {n}/{n} single failures keep the certificate"
    # and λ0 after each failure is what an independent eigen-solve says
    for r in w.singles:
        assert r.lambda0 == pytest.approx(smallest_positive(without(top, r.failures)), rel=1e-9)


def test_ranking_puts_broken_assumptions_first_then_by_margin():
    top = ring(6, [1])
    w = what_if(top, gains_for(0.05))
    keys = [r.severity for r in w.singles]
    assert keys == sorted(keys)
    assert w.singles[0].unreachable  # losing the only pin leaves everyone unreached
    assert w.singles[0].failures[0].kind in ("pin", "vehicle")


def random_geometric(n: int, radius: float, seed: int, pin_every: int = 10):
    from scipy.spatial import cKDTree

    pts = np.random.default_rng(seed).uniform(0, 1, (n, 3))
    pairs = cKDTree(pts).query_pairs(radius, output_type="ndarray")
    doc = {"followers": n, "edges": [[int(i) + 1, int(j) + 1] for i, j in pairs],
           "leader": list(range(1, n + 1, pin_every))}
    return parse_topology(doc, "rgg.yaml")


@pytest.mark.slow
def test_the_fast_route_of_a_large_fleet_equals_exact_recertification():
    top = random_geometric(90, 0.32, seed=4)
    assert top.n_followers > EVERY_FAILURE_LIMIT and top.schedule is None
    dep = gains_for(0.8 * design(top, DesignSettings()).analysis.lambda0, 0.5, 0.1)
    w = what_if(top, dep)
    exact = {r.label: r for r in recertified_failures(top, dep, [r.failures for r in w.singles])}
    for r in w.singles:
        e = exact[r.label]
        assert r.certified == e.certified and r.unreachable == e.unreachable
        if not r.unreachable:
            assert r.lambda0 == pytest.approx(e.lambda0, rel=1e-9, abs=1e-12)
            assert r.decay_obs <= e.decay_obs + 1e-9  # the fast route's decay is a lower bound


@st.composite
def graphs_with_pins(draw):
    n = draw(st.integers(2, 14))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    edges = draw(st.lists(st.sampled_from(pairs), unique=True, min_size=1, max_size=len(pairs)))
    pins = draw(st.lists(st.integers(0, n - 1), unique=True, min_size=1, max_size=n))
    doc = {"followers": n, "edges": [[i + 1, j + 1] for i, j in edges], "leader": [p + 1 for p in pins]}
    return parse_topology(doc, "g.yaml")


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(graphs_with_pins())
def test_tarjan_cuts_equal_relabelling_every_failed_graph(top):
    g = mode_graph(top.modes[0], top.n_followers)
    cuts = _Cuts(g.n, g.i, g.j, g.b)
    names = {name: k for k, name in enumerate(top.followers)}
    edges = {frozenset((top.followers[i], top.followers[j])): (i, j, w) for i, j, w in top.modes[0].edges}
    nominal = {top.followers[k] for k in g.unreachable}
    for f in failures_of(top):
        failed = without(top, (f,))
        m = failed.modes[0]
        i, j = (np.array([e[c] for e in m.edges], dtype=int) for c in (0, 1))
        labels = component_labels(failed.n_followers, 1, np.zeros(i.size, dtype=int), i, j)[0]
        pinned = {labels[p] for p, _ in m.pins}
        brute = {failed.followers[k] for k in range(failed.n_followers) if labels[k] not in pinned}
        fast = {top.followers[k] for k in cuts.unreached(f, names, edges)}
        assert fast | nominal == brute | nominal, f.label


def test_pairs_are_all_double_failures_when_few():
    top = ring(5, [1, 3])
    w = what_if(top, gains_for(0.05), pairs=True)
    n = len(w.singles)
    assert w.pairs_total == n * (n - 1) // 2 == len(w.pairs)
    assert all(len(r.failures) == 2 for r in w.pairs)


def test_whatif_json(tmp_path, cli):
    r = cli("whatif", CONFIGS / "ring8.yaml", "--json")
    doc = json.loads(r.stdout)
    assert r.exit_code == doc["exit_code"] == (0 if doc["secure"] else 1)
    assert len(doc["singles"]) == 8 + 1 + 8
    first = doc["singles"][0]
    assert set(first) >= {"failure", "losses", "lambda0", "assumption_holds", "unreachable", "certified", "decay",
                          "monodromy", "margin", "reasons"}
    assert doc["summary"].startswith("N-1 NOT secure")  # one pin: losing it leaves the ring unreached


# --------------------------------------------------------------------------------------------------
# whatif --redesign: is the topology N-1 securable if we redesign after a failure?
# --------------------------------------------------------------------------------------------------

RING6 = EXAMPLES / "ring6_two_pinned.yaml"


@pytest.mark.slow
def test_redesign_secures_the_two_pinned_ring_of_six_that_its_nominal_gains_do_not(cli):
    """Both readings on one ring: gains designed for the intact ring (min-gain, tight at its λ0) break
    on every loss that lowers λ0; a design per degraded topology certifies every one."""
    nominal = cli("whatif", RING6)
    assert nominal.exit_code == 1
    assert nominal.stdout.strip().splitlines()[-1].startswith("N-1 NOT secure: ")
    redesigned = cli("whatif", RING6, "--redesign")
    assert redesigned.exit_code == 0, redesigned.output
    assert redesigned.stdout.strip().splitlines()[-1] == (
        "N-1 securable by redesign: 14/14 single failures have a certified design")


@pytest.mark.slow
def test_redesigned_gains_are_certified_by_the_certificate_from_the_numbers():
    """Two methods agree on every failure: the redesign (spectra per component, `certify_analysis`)
    and `certify_gains` (stacked dense eigvalsh) on the degraded topology with the redesigned gains.

    Tolerances: λ0 of a symmetric H by two backward-stable eigensolvers agree to ``n ε ‖H‖`` (‖H‖ ≤
    max row sum ≤ 5 here), allowed 100×; a root of ``s³ + λ(l1 s² + l2 s + l3)`` of multiplicity up to 3
    moves by at most about ``(Δλ max l)^(1/3)`` when λ moves by Δλ, allowed 10×.
    """
    top = load_topology(RING6)
    w = what_if_redesign(top)
    assert w.secure and w.exit_code == 0 and len(w.singles) == len(failures_of(top))
    lam_tol = 100 * top.n_followers * np.finfo(float).eps * 5
    for r in w.singles:
        degraded = without(top, r.failures)
        syn = r.synthesis
        s = w.settings
        cert = certify_gains(Deployed(syn.gains, s.alpha_o, s.alpha_c), [degraded])[0]
        assert cert.certified and r.certified, (r.label, cert.reasons)
        assert r.lambda0 == pytest.approx(smallest_positive(degraded), abs=lam_tol)
        assert cert.lambda0 == pytest.approx(r.lambda0, abs=lam_tol)
        decay_tol = 10 * (lam_tol * float(np.max(np.abs(syn.L_s)))) ** (1 / 3)
        assert cert.decay_obs == pytest.approx(r.decay_obs, abs=decay_tol)
        assert cert.decay_ctl == pytest.approx(r.decay_ctl, abs=decay_tol)
        # posed at the least λ0 of its group: never above the failure's own
        assert r.lambda0 * (1 - SAME_LAMBDA0) <= syn.lambda0 <= r.lambda0 * (1 + 1e-15)
    # one synthesis per distinct λ0 (the ring's symmetries make many losses alike), counted independently
    distinct = np.unique(np.round([smallest_positive(without(top, (f,))) for f in failures_of(top)], 9))
    assert w.designs == distinct.size < len(w.singles)
    # and the per-topology pipeline, `design`, certifies each degraded ring too
    assert all(design(without(top, r.failures)).certificate.certified for r in w.singles)


@pytest.mark.slow
def test_redesign_names_the_failures_no_gains_can_help():
    """One pin: losing it, or its vehicle, leaves followers unreached — a property of the topology."""
    top = ring(6, [1])
    w = what_if_redesign(top)
    assert w.exit_code == 1 and len(w.singles) == 6 + 1 + 6
    hopeless = {r.label: r for r in w.singles if not r.certified}
    assert set(hopeless) == {"pin 1", "vehicle 1"}
    assert hopeless["pin 1"].unreachable == ("1", "2", "3", "4", "5", "6")
    assert hopeless["vehicle 1"].unreachable == ("2", "3", "4", "5", "6")
    assert all(w.verdict(r) == "unreachable" and r.synthesis is None for r in hopeless.values())
    assert w.singles[0].label in hopeless  # ranked first
    assert whatif_summary(w).startswith("N-1 NOT securable by redesign: 2/13 single failures have no certified design")


def test_redesign_reports_lmis_infeasible_at_the_degraded_lambda0(monkeypatch):
    """With the λ₀ normalisation these LMIs do not go infeasible on small graphs, so the solver's
    verdict is simulated below a threshold: what is checked is which failures it is blamed on."""
    from uuvsynth.errors import InfeasibleError
    from uuvsynth.lmi import synthesis

    real = synthesis.synthesize
    threshold = 0.15  # above λ0 after losing a pin or a pinned vehicle (0.109, 0.139), below the rest (≥ 0.198)

    def fake(lambda0, settings, switching=True):
        if lambda0 < threshold:
            raise InfeasibleError(f"observer LMI (62) (λ0 = {lambda0:.6g}): infeasible (infeasible)")
        return real(lambda0, settings, switching=switching)

    monkeypatch.setattr(synthesis, "synthesize", fake)
    top = load_topology(RING6)
    w = what_if_redesign(top)
    low = {r.label for r in w.singles if smallest_positive(without(top, r.failures)) < threshold}
    assert low and {r.label for r in w.broken} == low
    for r in w.broken:
        assert w.verdict(r) == "infeasible" and r.synthesis is None and not r.unreachable
        assert r.reasons[0].startswith(f"{RING6} without {r.label}: observer LMI (62)")


def test_redesign_of_a_schedule_whose_redesigned_gains_fail_the_monodromy():
    """The A7.4 counterexample: losing follower 1 leaves follower 2 alone and unpinned in every mode
    (no gains help); losing follower 2 leaves a schedule whose design has ρ_obs > 1 — designed, not
    certified — and `certify_gains` finds the same radius from the numbers."""
    top = load_topology(EXAMPLES / "a74_counterexample.yaml")
    w = what_if_redesign(top)
    assert w.exit_code == 1 and not w.secure
    r = next(r for r in w.singles if r.label == "vehicle 2")
    assert w.verdict(r) == "not certified" and r.synthesis is not None
    cert = certify_gains(Deployed(r.synthesis.gains, w.settings.alpha_o, w.settings.alpha_c),
                         [without(top, r.failures)])[0]
    assert not cert.certified and cert.monodromy.rho_obs > 1
    assert r.monodromy.rho_obs == pytest.approx(cert.monodromy.rho_obs, rel=1e-9)
    assert any(reason.startswith("monodromy rho_obs") for reason in r.reasons)
    assert all(w.verdict(x) == "unreachable" for x in w.singles if x is not r)


def test_redesign_solver_failure_is_an_error_that_names_the_failure(monkeypatch, cli):
    from uuvsynth.errors import SolverError
    from uuvsynth.lmi import synthesis

    def broken(lambda0, settings, switching=True):
        raise SolverError("observer LMI (62): solver CLARABEL failed (numerical trouble)")

    monkeypatch.setattr(synthesis, "synthesize", broken)
    r = cli("whatif", RING6, "--redesign")
    assert r.exit_code == 3 and r.stdout == ""
    assert r.stderr.startswith(f"uuvsynth: error: {RING6} without ") and r.stderr.count("\n") == 1
    assert "solver CLARABEL failed" in r.stderr


def test_redesign_with_gains_is_a_usage_error(tmp_path, cli):
    r = cli("whatif", RING6, "--redesign", "--gains", tmp_path / "any.gains.yaml")
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.startswith("uuvsynth: error: --redesign designs new gains") and r.stderr.count("\n") == 1


@pytest.mark.slow
def test_redesign_json_and_pairs(cli):
    r = cli("whatif", RING6, "--redesign", "--pairs", "--json")
    doc = json.loads(r.stdout)
    assert r.exit_code == doc["exit_code"] == 0 and doc["reading"] == "redesign" and doc["secure"]
    assert doc["design"]["alpha_o"] == 2.0 and doc["design"]["syntheses"] >= 1
    for s in doc["singles"]:
        assert s["verdict"] == "certified" and s["certified"]
        g = s["gains"]
        assert g["max_abs_L_s"] == max(abs(x) for x in g["L_s"]) and g["max_abs_K_s"] == max(abs(x) for x in g["K_s"])
    n = len(doc["singles"])
    assert doc["pairs"]["total"] == doc["pairs"]["evaluated"] == n * (n - 1) // 2
    # a pair cuts the ring in two arcs; an arc without a pin is unreached, and its verdict says so
    for p in doc["pairs"]["results"]:
        assert (p["verdict"] == "unreachable") == bool(p["unreachable"])
        assert p["gains"] is None if p["unreachable"] else p["gains"] is not None
    plain = json.loads(cli("whatif", RING6, "--json").stdout)
    assert plain["reading"] == "gains" and "verdict" not in plain["singles"][0]


@pytest.mark.slow
def test_a_design_for_a_smaller_lambda0_secures_what_the_own_design_does_not():
    """The paper's set without F1: the design at its own λ0 (smaller gains) fails the monodromy —
    `design` says so — but a design of the run for a smaller λ0 meets its LMIs too and certifies,
    which `certify_gains` confirms; without F3 none does, and the reason says how many were tried."""
    top = load_topology(CONFIGS / "paper_switching.yaml")
    w = what_if_redesign(top)
    by = {r.label: r for r in w.singles}
    f1, f3 = by["vehicle F1"], by["vehicle F3"]
    own = design(without(top, f1.failures))
    assert not own.certificate.certified and any(x.startswith("monodromy rho_obs") for x in own.certificate.reasons)
    assert f1.certified and f1.synthesis.lambda0 < f1.lambda0 * (1 - SAME_LAMBDA0)
    cert = certify_gains(Deployed(f1.synthesis.gains, w.settings.alpha_o, w.settings.alpha_c),
                         [without(top, f1.failures)])[0]
    assert cert.certified and cert.monodromy.rho_obs < 1
    assert not f3.certified and w.verdict(f3) == "not certified"
    assert f3.reasons[-1] == f"nor do the {w.designs - 1} designs for smaller λ0 certify it"
    assert [r.label for r in w.broken] == ["vehicle F3"]
