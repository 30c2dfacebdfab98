"""The sparse spectra of large fleets (uuvsynth.graph.spectra) checked against the dense paths they
replace, on fleets small enough for both: sparse extremes against eigvalsh, λ_min's certificates
against shift-invert Lanczos, and the summaries that replace eigenvalue lists."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.sparse as sp

from uuvsynth.errors import SpectrumError
from uuvsynth.graph import extremes, spectra
from uuvsynth.graph.kernel import gershgorin
from uuvsynth.graph.spectra import analyze, extreme_eigenvalues
from uuvsynth.graph.topology import blocks, topology_graphs
from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.report import analysis as report

from helpers import CONFIGS, RGG, generated


def component_blocks(top):
    g = topology_graphs(top)[0]
    for c in g.components:
        yield sp.csr_matrix(blocks(g, c.nodes[None])[0]), c.pinned


@pytest.mark.slow
@pytest.mark.parametrize("thin", [True, False], ids=["factorised", "lanczos"])
@pytest.mark.parametrize("top", [generated(300, graph="ring", pins={"every": 30}),
                                 generated(240, graph="grid", rows=12, cols=20, pins=[1]),
                                 generated(400, **RGG),
                                 generated(60, graph="line", pins=[30])], ids=["ring", "grid", "rgg", "line"])
def test_sparse_extremes_bound_the_dense_spectrum(top, thin, monkeypatch):
    """λ_min is a lower bound within the stated gap of eigvalsh's; λ_max is eigvalsh's to 1e-6 or
    Gershgorin's bound above it — for pinned and unpinned components, by both sparse routes."""
    if not thin:
        monkeypatch.setattr(extremes, "ENVELOPE_LIMIT", 0)  # force the Lanczos route
        monkeypatch.setattr(extremes, "FACTOR_FLOPS", 0)
    unpinned = parse_topology({"followers": top.n_followers, "modes": {"m": {"edges": [
        [i + 1, j + 1, w] for i, j, w in top.modes[0].edges]}, "n": {"leader": [1]}}, "schedule": {"dwell": 1.0}},
        "u.yaml")
    for t in (top, unpinned):
        for H, pinned in component_blocks(t):
            if H.shape[0] < 3:
                continue
            lam = np.linalg.eigvalsh(H.toarray())
            exact_low = lam[0] if pinned else lam[1]
            low, high = extreme_eigenvalues(H, pinned)
            rounding = 10 * H.shape[0] * np.finfo(float).eps * lam[-1]  # eigvalsh's own accuracy
            assert low <= exact_low + rounding
            # the stated gap: verified bound ≥ (1 − gap) λ_min, by both routes
            gap = extremes.VERIFY_GAP if pinned else extremes.LAPLACIAN_GAP
            assert exact_low - low <= gap * exact_low + rounding
            assert abs(high - lam[-1]) <= 1e-6 * lam[-1] or lam[-1] <= high == gershgorin(H)


def rgg(n: int, degree: float, dim: int, seed: int = 1, every: int = 100):
    """A random-geometric fleet in the unit square or cube with the given mean degree (fewer at the
    walls), 1 % pinned, and its largest component's sparse block."""
    ball = np.pi if dim == 2 else 4 * np.pi / 3
    top = generated(n, graph="random-geometric", range=float((degree / (n * ball)) ** (1 / dim)), box=[1.0] * dim,
                    seed=seed, pins={"every": every, "reach_all": True})
    g = topology_graphs(top)[0]
    c = max(g.components, key=lambda c: c.size)
    return top, sp.csr_matrix(g.H)[c.nodes][:, c.nodes]


def shift_invert_lowest(H) -> tuple[float, float]:
    """λ_min by shift-invert Lanczos (an independent method) and its accuracy: ARPACK's Ritz value
    of H⁻¹ is good to about n ε κ(H) relative, κ(H) ≤ Gershgorin / λ_min."""
    from scipy.sparse.linalg import eigsh

    lam = float(eigsh(H.tocsc(), k=1, sigma=0, which="LM", return_eigenvectors=False)[0])
    return lam, 10 * H.shape[0] * np.finfo(float).eps * float(np.max(2 * H.diagonal())) / lam


@pytest.mark.slow
@pytest.mark.parametrize("dim, degree, n", [(2, 4, 3000), (2, 8, 3000), (2, 16, 3000), (3, 4, 4000), (3, 8, 4000),
                                            (3, 16, 4000), (2, 5, 5000), (2, 5, 10000)])
@pytest.mark.parametrize("thin", [True, False], ids=["factorised", "lanczos"])
def test_random_geometric_lambda_min_is_verified_within_the_gap(dim, degree, n, thin, monkeypatch):
    """Against shift-invert Lanczos: the sparse λ_min is positive, never above the true value and
    within VERIFY_GAP of it. Before the certificate, the wide route's Collatz–Wielandt bound of a
    Ritz vector fell 1e-5 (3-D) to 5 % (2-D, degree 5, 5,000) below, and below zero (2-D, degree 5,
    10,000: −0.0229 for 7.88e-4)."""
    if not thin:
        monkeypatch.setattr(extremes, "ENVELOPE_LIMIT", 0)
        monkeypatch.setattr(extremes, "FACTOR_FLOPS", 0)
    _, H = rgg(n, degree, dim)
    true, accuracy = shift_invert_lowest(H)
    low, _ = extreme_eigenvalues(H, True)
    assert 0 < low <= true * (1 + accuracy)
    assert true - low <= (extremes.VERIFY_GAP + accuracy) * true


@pytest.mark.slow
def test_design_reports_the_true_lambda0_of_a_sparse_network(monkeypatch, tmp_path, cli):
    """Issue 15's failure at 10⁴ followers: before the certificate, `design` exited 3 with "λ0 =
    -15.1256: the structure matrices have no positive eigenvalue". Now it certifies, with λ0 within
    VERIFY_GAP below shift-invert Lanczos on the whole H."""
    import yaml

    monkeypatch.setattr(extremes, "ENVELOPE_LIMIT", 0)  # the wide route, as at 10⁵ followers

    monkeypatch.setattr(extremes, "FACTOR_FLOPS", 0)
    path = tmp_path / "sparse.yaml"
    radius = float(np.sqrt(5 / (1e4 * np.pi)))
    path.write_text(f"followers: 10000\ngenerate: {{graph: random-geometric, range: {radius!r}, "
                    "box: [1, 1], seed: 1, pins: {every: 100, reach_all: true}}\n")
    result = cli("design", path, "-o", tmp_path / "g.yaml")
    assert result.exit_code == 0, result.output
    lambda0 = yaml.safe_load((tmp_path / "g.yaml").read_text())["lambda0"]
    true, accuracy = shift_invert_lowest(sp.csr_matrix(topology_graphs(load_topology(path))[0].H))
    assert 0 < lambda0 <= true * (1 + accuracy) and true - lambda0 <= (extremes.VERIFY_GAP + accuracy) * true


def test_unverifiable_bound_is_a_spectrum_error_not_a_topology_verdict(monkeypatch, tmp_path, cli):
    """Conjugate gradients cut to one step cannot close the certificate: `design` exits 3 naming
    the failed bound, and never reports a negative λ0."""
    monkeypatch.setattr(extremes, "ENVELOPE_LIMIT", 0)
    monkeypatch.setattr(extremes, "FACTOR_FLOPS", 0)
    monkeypatch.setattr(spectra, "SPECTRUM_LIMIT", 50)
    monkeypatch.setattr(extremes, "CG_STEPS", 1)
    _, H = rgg(400, 8, 3)
    with pytest.raises(SpectrumError, match="λ_min not verified"):
        extreme_eigenvalues(H, True)
    path = tmp_path / "rgg.yaml"
    path.write_text("followers: 400\ngenerate: {graph: random-geometric, range: 0.16, box: [1, 1, 1], seed: 1, "
                    "pins: {every: 100, reach_all: true}}\n")
    result = cli("design", path, "-o", tmp_path / "g.yaml")
    assert result.exit_code == 3 and "λ_min not verified" in result.output
    assert "no positive eigenvalue" not in result.output and "Traceback" not in result.output
    assert not (tmp_path / "g.yaml").exists()


@pytest.mark.slow
def test_certificates_fail_above_the_true_value(monkeypatch):
    """Both proofs refuse a shift above λ_min (λ_2): the M-matrix certificate finds no positive x
    with H x > σ x, and the inertia of L − σI shows two negative pivots."""
    _, H = rgg(400, 8, 3)
    lam = np.linalg.eigvalsh(H.toarray())
    solve = extremes._shifted_solver(H, None)
    monkeypatch.setattr(extremes, "VERIFY_ROUNDS", 1)  # no retry from the certificate's Rayleigh quotient
    with pytest.raises(SpectrumError, match="λ_min not verified"):
        extremes._pinned_bound(H, float(np.mean(lam[:2])) / (1 - extremes.VERIFY_SHIFT), solve, "test")
    Lap = H - sp.diags(np.asarray(H.sum(axis=1)).ravel())  # drop the pins: a connected Laplacian
    mu = float(np.mean(np.linalg.eigvalsh(Lap.toarray())[1:3]))
    with pytest.raises(SpectrumError, match="2 negative pivots"):
        extremes._laplacian_bound(Lap.tocsr(), mu / (1 - extremes.VERIFY_SHIFT), "test")


@pytest.mark.slow
def test_unpivoted_factorisation_has_the_inertia_of_the_matrix():
    """Sylvester's law through SuperLU: with diag_pivot_thresh=0 and a symmetric order, the row and
    column permutations agree and the negative pivots count the eigenvalues below σ — checked for
    σ between consecutive eigenvalues of a Laplacian (eigvalsh's, separated by far more than its
    rounding)."""
    _, H = rgg(300, 8, 3)
    Lap = (H - sp.diags(np.asarray(H.sum(axis=1)).ravel())).tocsr()
    lam = np.linalg.eigvalsh(Lap.toarray())
    for k in (1, 2, 5, 40, lam.size):
        sigma = (lam[k - 1] + lam[k]) / 2 if k < lam.size else lam[-1] + 1.0
        lu = extremes._factor((Lap - sigma * sp.identity(lam.size)).tocsr())
        assert np.array_equal(lu.perm_r, lu.perm_c)
        assert int(np.sum(lu.U.diagonal() < 0)) == k


@pytest.mark.slow
def test_analysis_above_the_limit_keeps_extremes_and_lambda0(monkeypatch):
    top = generated(400, **RGG)
    listed = analyze(top)
    monkeypatch.setattr(spectra, "SPECTRUM_LIMIT", 50)
    extremes = analyze(top)
    assert listed.listed and not extremes.listed
    assert extremes.lambda0 == pytest.approx(listed.lambda0, rel=1e-7)
    assert extremes.lambda0 <= listed.lambda0 * (1 + 1e-12)
    m, n = listed.modes[0], extremes.modes[0]
    assert n.count == m.count and n.zero_count == m.zero_count
    assert n.lambda_max == pytest.approx(m.lambda_max, rel=1e-6)


def test_summaries_replace_lists_above_the_list_limit():
    top = generated(150, **{**RGG, "range": 18.0, "pins": {"every": 50}})
    a = analyze(top)
    summary = report.analysis_document(a)["modes"]["fixed"]
    full = report.analysis_document(a, full=True)["modes"]["fixed"]
    assert summary["eigenvalues"] is None and len(full["eigenvalues"]) == 150
    assert sum(int(k) * v for k, v in summary["component_sizes"].items()) == 150
    unreached = [n for c in full["components"] if not c["pinned"] for n in c["nodes"]]
    assert summary["unreached_count"] == len(unreached) > 0 and summary["unreached"] == unreached[:report.SHOWN_NAMES]
    assert summary["zeros"] + summary["positive"] == 150
    assert summary["lambda_min"] == full["lambda_min"]
    # small modes keep their lists
    small = report.analysis_document(analyze(load_topology(CONFIGS / "paper_switching.yaml")))
    assert all(m["eigenvalues"] is not None for m in small["modes"].values())


def test_analyze_full_spectrum_flag_lists_every_eigenvalue(tmp_path, cli):
    path = tmp_path / "ring.yaml"
    path.write_text("followers: 120\ngenerate: {graph: ring, pins: {every: 12}}\n")
    summary = cli("analyze", path)
    full = cli("analyze", path, "--full-spectrum", "--json")
    assert summary.exit_code == 0 and full.exit_code == 0
    assert "summarised" in summary.output and len(summary.output.splitlines()) < 10
    lam = json.loads(full.output)["modes"]["fixed"]["eigenvalues"]
    # ring with a pin every 12: spectrum of (circulant Laplacian + periodic pins), checked by eigvalsh
    g = topology_graphs(load_topology(path))[0]
    assert np.allclose(lam, np.linalg.eigvalsh(g.H.toarray() if sp.issparse(g.H) else g.H), atol=1e-12)
