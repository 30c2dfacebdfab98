"""Large-fleet certificate paths (uuvsynth.certificate) against the dense ones they replace: the
interval decay test over [λ_min, Gershgorin] against the listed eigenvalues, and the modal Arnoldi
monodromy against dense expm."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uuvsynth.certificate import periodic, radius
from uuvsynth.certificate.recertify import Deployed, certify_analysis
from uuvsynth.graph import spectra
from uuvsynth.graph.spectra import analyze
from uuvsynth.io.config import load_topology
from uuvsynth.study.design import design

from helpers import CONFIGS, EXAMPLES, RGG, generated


@pytest.mark.slow
def test_interval_certificate_is_never_more_optimistic_than_the_listed_one(monkeypatch):
    """Tested over [λ_min, Gershgorin] instead of eigenvalue by eigenvalue: same verdict for a
    design, an achieved decay no better, and a failure found when gains are cut."""
    top = generated(400, **RGG)
    d = design(top)
    deployed = Deployed(d.synthesis.gains, top.design.observer_decay, top.design.controller_decay)
    listed = certify_analysis(analyze(top), deployed)
    monkeypatch.setattr(spectra, "SPECTRUM_LIMIT", 50)
    interval = certify_analysis(analyze(top), deployed)
    assert listed.certified and interval.certified
    assert interval.decay_obs <= listed.decay_obs + 1e-9 and interval.decay_ctl <= listed.decay_ctl + 1e-9
    assert any("worst over the interval" in c.detail for c in interval.checks)
    weak = replace(deployed, gains=replace(deployed.gains, L_s=deployed.gains.L_s * 1e-3))
    assert not certify_analysis(analyze(top), weak).certified


@pytest.mark.parametrize("path", [CONFIGS / "paper_switching.yaml", EXAMPLES / "a74_counterexample.yaml",
                                  pytest.param(None, marks=pytest.mark.slow)],
                         ids=["paper", "a74", "dropout-rgg"])
def test_modal_arnoldi_monodromy_equals_dense(path, monkeypatch):
    top = load_topology(path) if path else generated(
        90, **{**RGG, "range": 30.0, "modes": {"count": 3, "dropout": 0.4, "dwell": 0.3}})
    a = analyze(top)
    L_s, K_s = np.array([50.027, 201.31, 270.12]), np.array([-6.4304, -9.9311])
    dense = periodic.monodromy(a, L_s, K_s)
    monkeypatch.setattr(periodic, "DENSE_MONODROMY", 1)
    modal = periodic.monodromy(a, L_s, K_s)
    assert dense.method == "dense" and modal.method == "modal Arnoldi"
    # ARPACK is asked for ARNOLDI_TOL relative accuracy; the margin covers a hundred times that
    for x, y in ((dense.rho_obs, modal.rho_obs), (dense.rho_ctl, modal.rho_ctl)):
        assert abs(x - y) <= 10 * radius.ARNOLDI_TOL * max(x, 1e-300)
    assert modal.limit == 1.0 - radius.ARNOLDI_MARGIN < dense.limit


@pytest.mark.slow
def test_modal_monodromy_catches_the_a74_divergence(monkeypatch):
    monkeypatch.setattr(periodic, "DENSE_MONODROMY", 1)
    top = load_topology(EXAMPLES / "a74_counterexample.yaml")
    d = design(top)
    assert not d.certificate.certified
    assert any("monodromy" in r for r in d.certificate.reasons)
