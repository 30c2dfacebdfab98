"""Certificate (SPEC A7): margins, assumptions, monodromy, dwell-time map, shipped configs."""

from __future__ import annotations

import itertools
from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest
import scipy.integrate as si

from uuvsynth.certificate.checks import certify
from uuvsynth.certificate.periodic import all_orders_bound, dwell_map, monodromy
from uuvsynth.errors import SolverError, TopologyError
from uuvsynth.graph.spectra import analyze
from uuvsynth.io.config import SOLVERS as SOLVERS_SUPPORTED
from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.lmi.channel import A_0s, A_s, controller_parts, error_operator, observer_parts
from uuvsynth.study.design import design

from helpers import (
    CONFIGS,
    EXAMPLES,
    TWO_MODE_COUNTEREXAMPLE,
    eig_conditioning,
    with_dwell,
)

SHIPPED = sorted(CONFIGS.glob("*.yaml"))
NOT_A_FIXED_TOPOLOGY = {"example1.yaml"}  # SPEC B2: loading it as fixed must fail
DIVERGE_ON_THEIR_NETWORK = {"paper_switching_remus100.yaml"}  # docs/network.md
# Their gains come from design.for_network (tests/test_shipped_network.py); here the LMI pipeline is
# checked on them like on every other file, with the idealised checks only: the LMI family's gains
# are not what the file flies.
FOR_NETWORK = {p.name for p in SHIPPED if load_topology(p).design.for_network}


# Every SDP solver the product accepts (config.SOLVERS) that cvxpy has here.
SOLVERS = [s for s in SOLVERS_SUPPORTED if s in cp.installed_solvers()]


def _matrix():
    for path, form, strict, solver in itertools.product(SHIPPED, ("channel", "full"), (False, True), SOLVERS):
        # SCS needs 1–20 s for a 15×15 LMI (Clarabel 0.5–1.5 s, the channel form 50 ms); the quick
        # loop keeps the channel form with the default solver.
        slow = form == "full" or solver == "SCS"
        marks = [pytest.mark.slow] if slow else []
        ident = f"{path.stem}-{form}-{'paper-strict' if strict else 'default'}-{solver}"
        yield pytest.param(path, form, strict, solver, marks=marks, id=ident)


@pytest.mark.parametrize("path,formulation,strict,solver", list(_matrix()))
def test_every_shipped_config_certifies(path, formulation, strict, solver):
    """Config × formulation × preset × solver: certified, or the documented failure (docs/method.md)."""
    top = load_topology(path)
    settings = replace(top.design, formulation=formulation, paper_strict=strict, solver=solver, for_network=False)
    if path.name in NOT_A_FIXED_TOPOLOGY:
        with pytest.raises(TopologyError, match=r"followers 3, 4 are not reachable"):
            design(top, settings)
        return
    try:
        d = design(top, settings)
    except SolverError as exc:
        # SCS (first order) can run out of iterations on the 15×15 LMI: exit 3, never a false verdict.
        assert (solver, formulation) == ("SCS", "full"), str(exc)
        assert "solver status 'optimal_inaccurate' and the independent check fails" in str(exc)
        assert exc.exit_code == 3
        return
    failed = [c for c in d.certificate.checks if not c.passed]
    if (solver, formulation) == ("SCS", "full") and failed:
        # SCS stops on an entrywise residual of its own tolerance; on a 30×30 LMI matrix that can
        # leave the largest eigenvalue above −ε/2, which only the independent check catches: exit 1.
        assert all(c.name.endswith("residual") for c in failed), d.certificate.reasons
        assert d.exit_code == 1
        return
    assert not failed, d.certificate.reasons
    if path.name in FOR_NETWORK:
        return
    if path.name in DIVERGE_ON_THEIR_NETWORK:  # the idealised checks pass; the file's network does not
        assert not d.certificate.certified and d.certificate.network.deso.rho > 1
        assert d.certificate.reasons == (d.certificate.network.reason,)
        assert d.exit_code == 1
        return
    assert d.certificate.certified, d.certificate.reasons
    assert d.exit_code == 0
    assert (d.certificate.monodromy is not None) == (top.schedule is not None and top.schedule.order == "cyclic")


@pytest.mark.parametrize("path", [p for p in SHIPPED if p.name not in NOT_A_FIXED_TOPOLOGY], ids=lambda p: p.name)
def test_margins_hold_on_the_full_error_systems(path):
    """Independent of the decoupling: eigenvalues of the N-vehicle matrices of (59) and (61) per mode.

    Each unpinned component c leaves the nilpotent A_s (3 zeros) and A_0s (2 zeros) undamped. Those
    zeros are proved structurally, not by eigvals (which resolves a Jordan block only to η^{1/3}):
    ``V = 1_c ⊗ I`` spans an invariant subspace with ``M V = V A`` up to the rounding of H's row sums
    and of the product, ``2n·eps·max row sum |M|``. The other eigenvalues are simple or semisimple (H
    is symmetric); each may be off by 10κη (eig_conditioning), far below the certified margins.
    """
    top = load_topology(path)
    d = design(top, replace(top.design, for_network=False))  # the LMI pipeline's gains
    s = d.synthesis.settings
    eps = np.finfo(float).eps
    for g in d.analysis.graphs:
        H = np.asarray(g.H)
        n = H.shape[0]
        unpinned = [c for c in g.components if not c.pinned]
        for M, A, alpha in ((error_operator(H, *observer_parts(d.synthesis.L_s)), A_s, s.alpha_o),
                            (error_operator(H, *controller_parts(d.synthesis.K_s)), A_0s, s.alpha_c)):
            m = len(A)
            for c in unpinned:
                V = np.kron(np.isin(np.arange(n), c.nodes)[:, None].astype(float), np.eye(m))
                assert np.abs(M @ V - V @ A).max() <= 2 * n * eps * np.abs(M).sum(axis=1).max()
            w, kappa, eta, _ = eig_conditioning(M)
            order = np.argsort(-w.real)[m * len(unpinned):]  # without the zeros of the nilpotent blocks
            assert np.all(w.real[order] <= -alpha + 10 * kappa[order] * eta)


def test_error_operator_is_the_kronecker_sum_for_stacks_eigenvalues_and_sparse_H():
    """``I ⊗ A + H ⊗ G`` against np.kron, term by term: every entry is one product (plus A on the
    diagonal blocks), so the forms agree exactly, the sparse one included."""
    import scipy.sparse as sp

    rng = np.random.default_rng(3)
    H = rng.normal(size=(4, 6, 6))
    A, G = rng.normal(size=(2, 3)), rng.normal(size=(2, 3))  # rectangular: the cascade term of (61)
    want = np.stack([np.kron(np.eye(6), A) + np.kron(h, G) for h in H])
    np.testing.assert_array_equal(error_operator(H, A, G), want)
    np.testing.assert_array_equal(error_operator(sp.csr_matrix(H[0]), A, G).toarray(), want[0])
    lam = rng.uniform(0.1, 3.0, size=(5, 7))  # eigenvalues as 1 × 1 structure matrices: A + λ G
    np.testing.assert_array_equal(error_operator(lam[..., None, None], A, G), A + lam[..., None, None] * G)


def test_lmi_residual_check_rejects_tampered_gains():
    d = design(load_topology(CONFIGS / "paper_fixed.yaml"))
    bad_obs = replace(d.synthesis.observer, Y=d.synthesis.observer.Y * 1.5)  # no longer satisfies the LMI
    cert = certify(d.analysis, replace(d.synthesis, observer=bad_obs))
    assert not cert.certified
    assert any("observer LMI (62) residual" in r for r in cert.reasons)


def test_decay_check_rejects_weak_gains():
    d = design(load_topology(CONFIGS / "paper_fixed.yaml"))
    weak = replace(d.synthesis, L_s=d.synthesis.L_s * 0.05)
    cert = certify(d.analysis, weak)
    assert not cert.certified and any(r.startswith("observer decay, mode G1") for r in cert.reasons)


def test_inaccurate_solve_rejected_when_check_fails():
    d = design(load_topology(CONFIGS / "paper_fixed.yaml"))
    obs = replace(d.synthesis.observer, Y=d.synthesis.observer.Y * 1.5, status="optimal_inaccurate")
    with pytest.raises(SolverError, match="optimal_inaccurate"):
        certify(d.analysis, replace(d.synthesis, observer=obs))
    ok = replace(d.synthesis.observer, status="optimal_inaccurate")
    cert = certify(d.analysis, replace(d.synthesis, observer=ok))
    assert cert.certified and any("accepted because the NumPy check passed" in n for n in cert.notes)


def test_paper_switching_monodromy_matches_integration():
    """Φ from expm products versus integrating (59) and (61) through one period with solve_ivp."""
    top = load_topology(CONFIGS / "paper_switching.yaml")
    d = design(top)
    L_s, K_s = d.synthesis.L_s, d.synthesis.K_s
    n = top.n_followers

    def flow(make, size):
        Phi = np.eye(size)
        for k, tau in zip(top.schedule.sequence, top.schedule.dwell):
            M = make(d.analysis.graphs[k].H)
            sol = si.solve_ivp(lambda t, x, M=M: (M @ x.reshape(size, size)).ravel(), (0, tau), Phi.ravel(),
                               method="DOP853", rtol=1e-11, atol=1e-13)
            Phi = sol.y[:, -1].reshape(size, size)
        return np.max(np.abs(np.linalg.eigvals(Phi)))

    rho_obs = flow(lambda H: error_operator(H, *observer_parts(L_s)), 3 * n)
    rho_ctl = flow(lambda H: error_operator(H, *controller_parts(K_s)), 2 * n)
    mono = d.certificate.monodromy
    assert mono.rho_obs == pytest.approx(rho_obs, rel=1e-6)
    assert mono.rho_ctl == pytest.approx(rho_ctl, rel=1e-6)
    assert mono.rho_obs < 1 and mono.rho_ctl < 1
    assert mono.rate_obs == pytest.approx(np.log(mono.rho_obs) / 2.0)


@pytest.mark.slow
def test_counterexample_a74_is_rejected(counterexample):
    """Jointly connected, no mode connected on its own, and divergent at dwell 0.5 s (SPEC A7.4)."""
    a = analyze(counterexample)
    assert a.assumption.holds
    assert all(any(not c.pinned for c in m.components) for m in a.modes)  # no single mode reaches all
    d = design(counterexample)
    assert d.certificate.monodromy.rho_obs > 1
    assert not d.certificate.certified
    assert any(r.startswith("monodromy rho_obs") for r in d.certificate.reasons)
    # Every per-eigenvalue margin still passes: only the monodromy catches it.
    assert all(c.passed for c in d.certificate.checks if "decay" in c.name)


@pytest.mark.slow
def test_dwell_map_finds_stable_and_unstable_dwell_times(counterexample):
    d = design(counterexample)
    grid = np.linspace(0.05, 4.0, 160)
    m = dwell_map(d.analysis, d.synthesis.L_s, d.synthesis.K_s, grid)
    unstable = (m.rho_obs >= 1) | (m.rho_ctl >= 1)
    assert unstable.any() and (~unstable).any()
    assert m.stable  # summarised as intervals of the grid
    for lo, hi in m.stable:
        inside = (grid >= lo) & (grid <= hi)
        assert not unstable[inside].any()
    # A point of the map equals the exact test run on that schedule.
    tau = m.stable[0][0]
    top = parse_topology(with_dwell(TWO_MODE_COUNTEREXAMPLE, float(tau)), "t.yaml")
    mono = monodromy(analyze(top), d.synthesis.L_s, d.synthesis.K_s)
    k = int(np.flatnonzero(grid == tau)[0])
    assert mono.rho_obs == pytest.approx(m.rho_obs[k], rel=1e-10)
    assert design(top).certificate.certified


@pytest.mark.slow
def test_all_orders_bound_is_an_upper_bound_on_the_cyclic_rate():
    """JSR ≥ ρ(Φ_cyclic)^(1/M), so a valid upper bound must exceed it."""
    doc = load_topology(CONFIGS / "paper_switching.yaml")
    random_top = replace(doc, schedule=replace(doc.schedule, order="random"))
    d = design(random_top)
    b_obs, b_ctl, m = all_orders_bound(d.analysis.graphs, random_top.schedule, d.synthesis.L_s, d.synthesis.K_s)
    cyc = monodromy(d.analysis, d.synthesis.L_s, d.synthesis.K_s)
    M = len(doc.schedule.sequence)
    assert m >= M
    assert b_obs >= cyc.rho_obs ** (1 / M) - 1e-12
    assert b_ctl >= cyc.rho_ctl ** (1 / M) - 1e-12
    assert d.certificate.monodromy is None
    assert any("random-order schedule" in n for n in d.certificate.notes)
    names = [c.name for c in d.certificate.checks]
    assert "all-orders bound obs" in names and "all-orders bound ctl" in names


@pytest.mark.slow
def test_example_counterexample_file_matches_the_fixture():
    top = load_topology(EXAMPLES / "a74_counterexample.yaml")
    assert not design(top).certificate.certified
