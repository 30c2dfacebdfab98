"""What raises λ0 (uuvsynth.graph.suggest, ``analyze --suggest``), and the design failures that point to it."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from uuvsynth.graph.suggest import suggest
from uuvsynth.graph.topology import mode_graph
from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.report.certification import follow_up_text
from uuvsynth.study.design import design

from helpers import CONFIGS, line, ring, smallest_positive


def fd_allowance(lam: np.ndarray, U: np.ndarray, v: np.ndarray, h: float) -> float:
    """Error of the forward difference ``(λ_min(H + h vvᵀ) − λ_min(H))/h`` against dλ_min/dh = (vᵀu₀)².

    Truncation: ``h·|λ''|/2`` with ``λ'' = 2 Σ_{j>0} (vᵀu₀)²(vᵀu_j)²/(λ₀ − λ_j)`` (second-order
    perturbation theory), doubled for the third-order rest; rounding: two eigenvalues each within
    ``n·eps·‖H‖`` (eigvalsh is backward stable), divided by h.
    """
    c = v @ U
    second = 2 * np.sum(c[0] ** 2 * c[1:] ** 2 / np.abs(lam[0] - lam[1:]))
    return h * second + 2 * len(lam) * np.finfo(float).eps * np.abs(lam).max() / h


def test_suggestions_raise_lambda0_and_the_first_order_estimate_is_the_derivative():
    top = ring(8, [1])
    picks = suggest(top, 3)
    assert len(picks) == 3
    g = mode_graph(top.modes[0], 8)
    lam, U = np.linalg.eigh(g.dense_H())
    n, eps = len(lam), np.finfo(float).eps
    # λ_min by another route is within n·eps·‖H‖ of eigh's; u₀ within that over the spectral gap
    rounding = 2 * n * eps * lam[-1]
    before = smallest_positive(top)
    assert abs(picks[0].before - before) <= rounding
    for a, b in itertools.pairwise(picks):
        assert abs(b.before - a.after) <= 2 * n * eps * (lam[-1] + 2)  # a pick adds a weight ≤ 1 twice
    assert all(p.after > p.before for p in picks)
    # the estimate is the derivative of λ_min in the added weight: check it by a finite difference
    u = U[:, 0]
    k = top.followers.index(picks[0].nodes[0])
    assert picks[0].kind == "pin"
    assert abs(picks[0].estimate - u[k] ** 2) <= 2 * abs(u[k]) * rounding / (lam[1] - lam[0])
    h = 1e-6
    H = g.dense_H().copy()
    H[k, k] += h
    e_k = np.eye(n)[k]
    assert abs((np.linalg.eigvalsh(H)[0] - lam[0]) / h - picks[0].estimate) <= fd_allowance(lam, U, e_k, h)


def test_suggest_link_sensitivity_matches_a_finite_difference():
    top = line(6)
    g = mode_graph(top.modes[0], 6)
    lam, U = np.linalg.eigh(g.dense_H())
    u = U[:, 0]
    i, j, h = 0, 5, 1e-6
    H = g.dense_H().copy()
    H[i, i] += h
    H[j, j] += h
    H[i, j] -= h
    H[j, i] -= h
    v = np.eye(6)[i] - np.eye(6)[j]  # the added link is h·vvᵀ
    assert abs((np.linalg.eigvalsh(H)[0] - lam[0]) / h - (u[i] - u[j]) ** 2) <= fd_allowance(lam, U, v, h)


def test_analyze_suggest_cli(cli):
    r = cli("analyze", CONFIGS / "paper_switching.yaml", "--suggest", "2", "--json")
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    assert doc["suggestions"] and all(s["lambda_min_after"] > s["lambda_min_before"] for s in doc["suggestions"])
    r = cli("analyze", CONFIGS / "ring8.yaml", "--suggest", "1")
    assert f"λ0 with every suggestion: {smallest_positive(load_topology(CONFIGS / 'ring8.yaml')):.6g} →" in r.stdout


def test_failed_design_names_the_binding_eigenvalue_and_points_to_suggest(monkeypatch):
    """Since the λ₀ normalisation a long line designs fine, so the solver's failure is simulated: what
    is checked is that the error names where λ0 comes from."""
    from uuvsynth.errors import InfeasibleError
    from uuvsynth.study import design as pipeline

    def infeasible(*args, **kwargs):
        raise InfeasibleError("observer LMI (57): infeasible")

    monkeypatch.setattr(pipeline, "synthesize", infeasible)
    n = 40
    doc = {"followers": n, "edges": [[i, i + 1] for i in range(1, n)], "leader": [1]}
    with pytest.raises(InfeasibleError) as exc:
        design(parse_topology(doc, "longline.yaml"))
    msg = str(exc.value)
    assert msg.startswith("longline.yaml: observer LMI (57): infeasible; ")
    assert "the binding eigenvalue is λ0 = " in msg and "of mode fixed, component {1, 2, 3" in msg
    # the library carries the follow-up as data; the command line phrases it as its command
    assert "--" not in msg and exc.value.follow_up.follow_up == "suggest"
    assert exc.value.follow_up.args == ("longline.yaml",)
    assert "`uuvsynth analyze longline.yaml --suggest 3`" in follow_up_text(exc.value.follow_up)


@pytest.mark.slow
def test_failed_monodromy_says_which_components_are_unreached_and_where_it_is_stable(tmp_path, cli):
    r = cli("design", "examples/a74_counterexample.yaml", "-o", tmp_path / "g.yaml")
    hint = next(x for x in r.stdout.splitlines() if x.startswith("  hint:"))
    assert "in A {2}; in B {1, 2}" in hint and "stable common dwell times per mode: [" in hint
