"""The thin CLI's library side: option groups are the override keywords, one dwell grid, one way to
obtain gains, and checks matched by kind."""

from __future__ import annotations

import click
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from uuvsynth.certificate.checks import dwell_grid, schedule_dwell_map
from uuvsynth.certificate.recertify import CheckKind
from uuvsynth.cli.options import design_options, scenario_options
from uuvsynth.io.config import load_topology, override_design
from uuvsynth.io.output import dumps
from uuvsynth.io.scenario import override_verify
from uuvsynth.report.gainsfile import gains_document
from uuvsynth.study.design import design
from uuvsynth.study.gains import obtain_gains, recertify_files

from helpers import CONFIGS

SWITCHING = CONFIGS / "paper_switching.yaml"


@pytest.fixture(scope="module")
def switching():
    return design(load_topology(SWITCHING))


def _collected(decorator, args=()):
    got = {}

    @click.command()
    @decorator
    def cmd(**kwargs):
        got.update(kwargs)

    result = CliRunner().invoke(cmd, list(args), catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return got


def test_option_groups_not_given_leave_the_file_as_it_is():
    top = load_topology(CONFIGS / "paper_switching_remus100.yaml")
    scenario = _collected(scenario_options)["scenario"]
    assert override_verify(top.verify, **scenario) == top.verify
    assert override_design(top.design, **_collected(design_options)["design"]) == top.design


def test_option_groups_reach_the_settings():
    top = load_topology(SWITCHING)
    args = ["--duration", "7", "--no-baseline", "--sensing-rate", "10", "--noise", "0.05"]
    scenario = _collected(scenario_options, args)["scenario"]
    s = override_verify(top.verify, **scenario)
    assert (s.duration, s.baseline, s.sensing.rate, s.sensing.noise) == (7.0, False, 10.0, 0.05)
    d = override_design(top.design, **_collected(design_options, ["--gamma", "3", "--solver", "clarabel"])["design"])
    assert d.gamma == 3.0 and d.solver == "CLARABEL"


@pytest.mark.parametrize("dwell", [(0.5,), (0.3, 3.0)])
def test_dwell_grid_holds_the_schedule_dwells(dwell):
    grid = dwell_grid(dwell)
    assert grid[0] == 0.02 and grid[-1] == max(4.0, 4 * max(dwell)) and np.all(np.diff(grid) > 0)


def test_dwell_map_passes_through_the_certificate(switching):
    """The map (hint and figure) at the schedule's own common dwell is the certificate's monodromy."""
    analysis, sched = switching.analysis, switching.analysis.topology.schedule
    assert len(set(sched.dwell)) == 1
    m = schedule_dwell_map(analysis, switching.gains.L_s, switching.gains.K_s, budget=np.inf)
    assert m.complete and np.allclose(np.sort(m.dwell), dwell_grid(sched.dwell), rtol=0, atol=1e-12)
    k = int(np.argmin(np.abs(m.dwell - sched.dwell[0])))
    assert abs(m.dwell[k] - sched.dwell[0]) < 1e-12  # the grid's step divides the dwell
    mono = switching.certificate.monodromy
    assert m.rho_obs[k] == pytest.approx(mono.rho_obs, rel=1e-9)
    assert m.rho_ctl[k] == pytest.approx(mono.rho_ctl, rel=1e-9)


def test_gains_read_back_are_the_designed_ones(switching, tmp_path):
    top = switching.analysis.topology
    path = tmp_path / "g.yaml"
    path.write_text(dumps(gains_document(switching), str(path)))
    read = obtain_gains(top, path, analysis=switching.analysis, same_topology=True)
    designed = obtain_gains(top)
    for name in ("L_s", "K_s", "baseline_K_s"):
        np.testing.assert_array_equal(getattr(read.gains, name), getattr(designed.gains, name))
    assert read.idealised == designed.idealised is True and read.warnings == () and read.design is None
    assert designed.path is None and designed.design is not None and read.origin == f"from {path}"


def test_a_gains_file_whose_verdict_is_wrong_is_named(switching, tmp_path):
    top = switching.analysis.topology
    doc = yaml.safe_load(dumps(gains_document(switching), "g.yaml"))
    doc["certificate"]["certified"] = False  # the numbers certify; the file says they do not
    path = tmp_path / "lying.yaml"
    path.write_text(yaml.safe_dump(doc))
    read = obtain_gains(top, path, analysis=switching.analysis)
    assert read.idealised is True and len(read.warnings) == 1 and str(path) in read.warnings[0]
    results = recertify_files(path, [SWITCHING, CONFIGS / "example1.yaml", tmp_path / "missing.yaml"])
    assert results[0].certificate.certified and results[0].warning == read.warnings[0]
    assert [r.error.exit_code for r in results[1:]] == [2, 2] and results[1].certificate is None


def test_checks_are_matched_by_kind(switching):
    kinds = {c.kind for c in switching.certificate.checks}
    assert {CheckKind.POSITIVE_DEFINITE, CheckKind.LMI_RESIDUAL, CheckKind.OBSERVER_DECAY,
            CheckKind.CONTROLLER_DECAY, CheckKind.ASSUMPTION, CheckKind.MONODROMY} <= kinds
    for c in switching.certificate.checks:
        assert c.kind.decay == c.name.startswith(("observer decay", "controller decay"))
        assert (c.kind is CheckKind.MONODROMY) == c.name.startswith("monodromy")
        assert c.computed
