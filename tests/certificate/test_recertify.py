"""The certificate from the numbers (NumPy only): agreement with the design, batches, deployed gains."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla
import yaml
from hypothesis import example, given, settings
from hypothesis import strategies as st

from uuvsynth.certificate.recertify import Deployed, certify_analysis, certify_gains, with_network
from uuvsynth.graph.spectra import analyze
from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.lmi.channel import (
    controller_decay,
    controller_parts,
    decays_at_least,
    error_operator,
    expm,
    interval_decay,
    observer_decay,
    observer_parts,
)
from uuvsynth.study.design import design

from helpers import CONFIGS, DATA, EXAMPLES, eig_conditioning

SHIPPED = [p for p in sorted(CONFIGS.glob("*.yaml")) if p.name != "example1.yaml"] + [
    EXAMPLES / "a74_counterexample.yaml"
]
PAPER = [50.027, 201.31, 270.12], [-6.4304, -9.9311]



@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_numbers_agree_with_the_design_certificate(path):
    """Every decay, assumption and monodromy check of the design is recomputed identically from the
    gains alone — by the single-topology route and by the batch."""
    top = load_topology(path)
    d = design(top, replace(top.design, for_network=False))  # the LMI pipeline (for_network: test_netdesign)
    s = d.synthesis.settings
    dep = Deployed(d.synthesis.gains, s.alpha_o, s.alpha_c)
    design_checks = {c.name: c for c in d.certificate.checks if not c.name.startswith(("P ", "X ", "observer LMI",
                                                                                         "controller LMI", "full "))}
    for cert in (certify_analysis(d.analysis, dep), certify_gains(dep, [top])[0]):
        cert = with_network(cert, top, d.synthesis.gains)  # the file's network, as `design` certified it
        assert cert.certified == d.certificate.certified
        assert (cert.network is None) == (d.certificate.network is None)
        if cert.network is not None:
            assert cert.network.deso.rho == d.certificate.network.deso.rho
        assert {c.name for c in cert.checks} == set(design_checks)
        for c in cert.checks:
            assert c.passed == design_checks[c.name].passed
            assert c.value == pytest.approx(design_checks[c.name].value, rel=1e-9, abs=1e-12)
        assert cert.lambda0 == pytest.approx(d.analysis.lambda0, rel=1e-12)


@st.composite
def small_fleets(draw):
    """A random fleet of 2–12 followers, fixed or with two modes, every follower reached by the union."""
    n = draw(st.integers(2, 12))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]

    def mode():
        edges = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=len(pairs)))
        pins = draw(st.lists(st.integers(0, n - 1), unique=True, min_size=1, max_size=3))
        return {"edges": [[i + 1, j + 1, draw(st.floats(0.2, 3.0))] for i, j in edges], "leader": [p + 1 for p in pins]}

    if draw(st.booleans()):
        doc = {"followers": n, **mode()}
    else:
        doc = {"followers": n, "modes": {"A": mode(), "B": mode()},
               "schedule": {"dwell": draw(st.sampled_from([0.2, 0.5, 1.0]))}}
    return parse_topology(doc, "random.yaml")


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.lists(small_fleets(), min_size=1, max_size=6))
def test_batch_equals_one_topology_at_a_time(tops):
    """The batched certificate (stacked kernel graphs, batched eigvalsh and decays) against the
    per-component analysis of each topology alone; the kernel itself is tested in test_kernel."""
    dep = Deployed(replace_gains(*PAPER), 2.0, 0.5)
    batch = certify_gains(dep, tops)
    for top, b in zip(tops, batch):
        one = certify_analysis(analyze(top), dep)
        assert b.certified == one.certified and b.unreachable == one.unreachable
        assert [c.name for c in b.checks] == [c.name for c in one.checks]
        for x, y in zip(b.checks, one.checks):
            assert x.passed == y.passed
            assert x.value == pytest.approx(y.value, rel=1e-8, abs=1e-9)
        assert sorted(b.notes) == sorted(one.notes)


def replace_gains(L, K):
    from uuvsynth.lmi.channel import Gains

    return Gains(np.array(L, float), np.array(K, float), np.array(K, float))


def abscissa_error(M: np.ndarray) -> float:
    """Bound on the error of ``max Re eig(M)`` as computed by any backward-stable method, M (n, n).

    First order, κη (eig_conditioning; ×10 for the second-order terms), where that stays below half
    the distance to the nearest other eigenvalue; otherwise Elsner's theorem,
    ``(2‖B‖ + η)^{1−1/n} η^{1/n}``, valid for any multiplicity (a triple root is only resolved to η^{1/3}).
    """
    w, kappa, eta, norm = eig_conditioning(M)
    n = len(M)
    gap = np.abs(w[:, None] - w[None, :]) + np.diag(np.full(n, np.inf))
    first = 10 * kappa * eta
    elsner = (2 * norm + eta) ** (1 - 1 / n) * eta ** (1 / n)
    return float(np.max(np.where(first < gap.min(axis=1) / 2, first, elsner)))


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=3, max_size=3), st.lists(st.floats(-20, 20), min_size=2, max_size=2),
       st.floats(1e-4, 30))
@example(L=[0.25, 1e-09, 0.0], K=[0.0, 0.0], lam=1.0)  # a root at 0 (l₃ = 0): was reported as decay −1e12
def test_closed_form_decay_equals_the_eigenvalues_of_the_blocks(L, K, lam):
    """Roots of the characteristic polynomials (closed form, polished) against LAPACK's eigvals.

    Allowance: twice abscissa_error (eigvals' bound, and a backward-stable closed form's), plus what
    the closed form adds. It deflates the cubic by its real root r (|r| ≤ R, Fujiwara's bound
    2·max|a_k|^{1/(n−k)}), so the quadratic's constant ``b + r(a + r)`` is off by up to
    ``δ = 4·eps·(|b| + R(|a| + R))``; a quadratic's roots move by at most √δ (half the square root of
    its discriminant's error), so does the controller's ``b² − 4c``. Its squares and cubes underflow
    for roots below tiny^(1/6) ≈ 5e-52: an absolute floor.
    """
    eps, floor = np.finfo(float).eps, np.finfo(float).tiny ** (1 / 6)
    lam = np.array([lam])
    one = lam[:, None, None]  # λ as a 1 × 1 structure matrix: the decoupled blocks (65)–(66)
    Mo = error_operator(one, *observer_parts(np.array(L)))[0]
    Mc = error_operator(one, *controller_parts(np.array(K)))[0]
    a, b, c = lam[0] * np.abs(L)
    R = 2 * max(a, np.sqrt(b), np.cbrt(c / 2))
    deflation = np.sqrt(4 * eps * (b + R * (a + R)))
    eo = -np.linalg.eigvals(Mo).real.max()
    assert abs(observer_decay(L, lam)[0] - eo) <= 2 * abscissa_error(Mo) + deflation + floor
    b, c = lam[0] * np.abs(K[::-1])  # s² − λk2 s − λk1
    discriminant = np.sqrt(4 * eps * (b * b + 4 * c))
    ec = -np.linalg.eigvals(Mc).real.max()
    assert abs(controller_decay(K, lam)[0] - ec) <= 2 * abscissa_error(Mc) + discriminant + floor


@pytest.mark.slow
def test_numpy_expm_equals_scipy():
    rng = np.random.default_rng(7)
    for scale in (0.01, 1.0, 30.0):
        M = rng.normal(size=(20, 9, 9)) * scale
        ref = np.stack([sla.expm(m) for m in M])
        np.testing.assert_allclose(expm(M), ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("lo,hi", [(0.12, 3.6), (0.003, 0.3), (1.0, 50.0), (0.5, 0.5)])
def test_interval_decay_is_the_least_decay_over_the_interval(lo, hi):
    L, K = np.array(PAPER[0]), np.array(PAPER[1])
    grid = np.geomspace(lo, hi, 20001) if hi > lo else np.array([lo])
    o, c = interval_decay(L, K, lo, hi)
    # a lower bound that the dense grid attains to within its spacing
    assert float(o) <= observer_decay(L, grid).min() + 1e-9 and float(o) >= observer_decay(L, grid).min() - 1e-5
    assert float(c) <= controller_decay(K, grid).min() + 1e-9 and float(c) >= controller_decay(K, grid).min() - 1e-5
    ok_o, ok_c = decays_at_least(L, K, [float(o) - 1e-6, float(o) + 1e-3], lo, hi)
    assert ok_o[0] and not ok_o[1]


@pytest.fixture(scope="module")
def paper_gains(tmp_path_factory, cli):
    path = tmp_path_factory.mktemp("g") / "paper.gains.yaml"
    assert cli("design", CONFIGS / "paper_switching.yaml", "-o", path).exit_code == 0
    return path


def test_certify_gains_accepts_the_paper_and_rejects_a_diverging_schedule(paper_gains, cli):
    r = cli("certify", "--gains", paper_gains, CONFIGS / "paper_fixed.yaml", CONFIGS / "paper_switching.yaml")
    assert r.exit_code == 0, r.stdout
    # λ0 of the path of 4 pinned at one end is 2 − 2 cos(π/9); the decay, −max Re eig(A_s − λ L_s C_s) over
    # the spectrum of H, independently with NumPy's eigenvalues
    L_s = np.array(yaml.safe_load(paper_gains.read_text())["observer"]["L_s"])
    H = np.array([[2, -1, 0, 0], [-1, 2, -1, 0], [0, -1, 2, -1], [0, 0, -1, 1]], dtype=float)
    decay = min(-np.linalg.eigvals(np.diag([1.0, 1.0], 1) - lam * np.outer(L_s, [1, 0, 0])).real.max()
                for lam in np.linalg.eigvalsh(H))
    assert r.stdout.splitlines()[0].startswith(
        f"PASS   {CONFIGS / 'paper_fixed.yaml'}  λ0 = {2 - 2 * np.cos(np.pi / 9):.6g}, decay obs {decay:.4g}")
    r = cli("certify", "--gains", paper_gains, CONFIGS / "paper_switching.yaml", DATA / "paper_g1_g2.yaml", "--json")
    assert r.exit_code == 1
    doc = json.loads(r.stdout)
    assert [d["certified"] for d in doc] == [True, False]
    assert set(doc[1]) == {"file", "certified", "exit_code", "reasons", "lambda0", "decay", "monodromy"}
    assert doc[1]["monodromy"]["rho_obs"] > 1 and doc[0]["monodromy"]["rho_obs"] < 1
    assert any(x.startswith("monodromy rho_obs") for x in doc[1]["reasons"])
    assert doc[0]["decay"]["observer"] >= 2.0 and doc[0]["decay"]["controller"] >= 0.5


def test_certify_gains_exit_code_is_the_worst_and_junit(paper_gains, tmp_path, cli):
    junit = tmp_path / "c.xml"
    r = cli("certify", "--gains", paper_gains, CONFIGS / "paper_fixed.yaml", CONFIGS / "ring8.yaml",
            CONFIGS / "example1.yaml", "--junit", junit)
    assert r.exit_code == 2
    lines = r.stdout.splitlines()
    assert lines[0].startswith("PASS") and lines[1].startswith("FAIL") and lines[2].startswith("ERROR")
    assert "followers 3, 4 are not reachable" in lines[2]
    assert "observer decay, mode fixed" in lines[1]  # a ring of 8 has a smaller λ0 than the paper's
    assert junit.read_bytes().startswith(b"<?xml")


def test_an_edited_gains_file_is_not_certified_and_the_mismatch_is_named(paper_gains, tmp_path, cli):
    doc = yaml.safe_load(paper_gains.read_text())
    doc["observer"]["L_s"] = [0.001, 0.001, 0.001]
    edited = tmp_path / "edited.yaml"
    edited.write_text(yaml.safe_dump(doc))
    r = cli("verify", CONFIGS / "paper_switching.yaml", "--gains", edited, "--model", "linear", "--duration", "1",
            "--no-baseline")
    assert "gains: from " in r.stdout and "(NOT certified)" in r.stdout
    warning = [x for x in r.stderr.splitlines() if "warning" in x]
    assert len(warning) == 1 and "certificate.certified says certified, but its gains are NOT certified" in warning[0]
    r = cli("certify", "--gains", edited, CONFIGS / "paper_switching.yaml")
    assert r.exit_code == 1 and "observer decay, mode G1" in r.stdout and "certificate.certified says" in r.stderr


def test_bad_gains_file_is_one_line(tmp_path, paper_gains, cli):
    doc = yaml.safe_load(paper_gains.read_text())
    doc["controller"]["K_s"] = ["a", 1]
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc))
    r = cli("certify", "--gains", bad, CONFIGS / "paper_fixed.yaml")
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "controller.K_s: expected 2 numbers" in r.stderr


@pytest.mark.slow
def test_recertifying_imports_neither_cvxpy_nor_scipy(paper_gains):
    """The command-line path of `certify --gains` on small fleets is NumPy only (docs/performance.md target)."""
    code = ("import sys\nfrom uuvsynth.cli.commands import main\n"
            f"sys.argv = ['uuvsynth', 'certify', '--gains', {str(paper_gains)!r}, "
            f"{str(CONFIGS / 'paper_switching.yaml')!r}]\n"
            "try:\n    main()\nexcept SystemExit as exc:\n    code = exc.code\n"
            "bad = sorted(m for m in sys.modules "
            "if m.split('.')[0] == 'cvxpy' or m in ('scipy.linalg', 'scipy.sparse'))\n"
            "print(code, bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip().splitlines()[-1]
    assert out == "0 []"


@pytest.mark.parametrize("big, re, im", [(-1e3, -1e-3, 2e-3), (-1e4, -1e-3, 1e-3), (-1e5, -1e-2, 5e-3),
                                         (-50.0, -0.01, 0.02), (-2e3, -0.3, 0.1)])
def test_closed_form_decay_keeps_a_slow_pair_beside_a_dominant_root(big, re, im):
    """A slow pair (or root) beside a fast root: the deflated quadratic must not lose the pair to the
    cancellation in ``a + r`` (it lost |a|/|β| of its digits). Exact roots, coefficients from exact
    rationals; the allowance is the roots' own condition: the coefficients' rounding (eps each)
    moves a simple root s by ``eps (|a| s² + |b| |s| + |c|) / |p′(s)|``, times 8."""
    from fractions import Fraction

    r, x, y = Fraction(big), Fraction(re), Fraction(im)
    g, b2 = x * x + y * y, -2 * x  # (s − r)(s² + b2 s + g)
    a, b, c = (float(v) for v in (b2 - r, g - r * b2, -r * g))
    s = complex(re, im)
    dp = abs(3 * s * s + 2 * a * s + b)
    assert dp > 0  # a simple root: a multiple one has no such condition number
    tol = 8 * np.finfo(float).eps * (abs(a) * abs(s) ** 2 + abs(b) * abs(s) + abs(c)) / dp
    lam = 1.0  # observer_decay(L, λ) is the cubic s³ + λl1 s² + λl2 s + λl3
    assert abs(-observer_decay(np.array([a, b, c]), np.array([lam]))[0] - re) <= tol
