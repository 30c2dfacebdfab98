"""Topology loading (SPEC B1): accepted forms, and every rejection as one line with file and path."""

from __future__ import annotations

import math

import pytest
from click.testing import CliRunner

from conftest import BAD, CONFIGS
from uuvsynth.cli import main
from uuvsynth.config import load_topology, parse_topology, override_design, DesignSettings
from uuvsynth.errors import ConfigError

BAD_FILES = sorted(BAD.glob("*.yaml"))


def expected_path(path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name} must start with '# expect: <yaml path>'"
    return first.removeprefix("# expect: ")


def test_corpus_is_large_enough():
    # Every rejection listed in SPEC B1 has at least one file; keep the corpus from shrinking unseen.
    assert len(BAD_FILES) >= 40


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_bad_file_one_line_exit_2_no_output(path, tmp_path):
    out = tmp_path / "gains.yaml"
    result = CliRunner().invoke(main, ["design", str(path), "-o", str(out)])
    assert result.exit_code == 2, result.output
    err = result.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in result.output + result.stderr
    assert str(path) in err  # names the file
    assert f": {expected_path(path)}" in err  # names the YAML path
    assert result.stdout == ""
    assert list(tmp_path.iterdir()) == []  # no output file, not even a temporary one


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_certify_reports_bad_file_without_traceback(path):
    result = CliRunner().invoke(main, ["certify", str(path)])
    assert result.exit_code == 2
    assert "Traceback" not in result.output + result.stderr


def test_did_you_mean():
    with pytest.raises(ConfigError, match=r"did you mean 'followers'"):
        parse_topology({"follwers": 2, "edges": [[1, 2]], "leader": [1]}, "t.yaml")
    with pytest.raises(ConfigError, match=r"design.observer_decy: unknown key .*did you mean 'observer_decay'"):
        parse_topology({"followers": 2, "edges": [[1, 2]], "leader": [1], "design": {"observer_decy": 1}}, "t.yaml")


def test_integer_followers_and_weights():
    top = parse_topology({"followers": 3, "edges": [[1, 2, 0.5], [2, 3]], "leader": {1: 2.0}}, "t.yaml")
    assert top.followers == ("1", "2", "3")
    assert top.modes[0].edges == ((0, 1, 0.5), (1, 2, 1.0))
    assert top.modes[0].pins == ((0, 2.0),)
    assert not top.switching and top.schedule is None


def test_duplicate_edge_same_weight_is_one_edge():
    top = parse_topology({"followers": 2, "edges": [[1, 2], [2, 1]], "leader": [1]}, "t.yaml")
    assert top.modes[0].edges == ((0, 1, 1.0),)


def test_schedule_defaults_and_lists():
    doc = {
        "followers": ["a", "b"],
        "modes": {"M1": {"leader": ["a"]}, "M2": {"edges": [["a", "b"]]}},
        "schedule": {"dwell": [0.25, 0.75]},
    }
    top = parse_topology(doc, "t.yaml")
    assert top.schedule.sequence == (0, 1)  # file order
    assert top.schedule.dwell == (0.25, 0.75)
    assert top.schedule.order == "cyclic"
    assert math.isclose(top.schedule.period, 1.0)


def test_formation_and_sections():
    top = load_topology(CONFIGS / "line6_formation.yaml")
    assert top.formation[1] == (-10.0, 10.0, 0.0, 0.0, 0.0)
    assert top.design == DesignSettings(observer_decay=2.5)  # the file sets only this one
    assert top.verify.thresholds.e_p == 0.05


def test_sha256_is_of_the_file_bytes(tmp_path):
    import hashlib

    src = (CONFIGS / "paper_switching.yaml").read_bytes()
    p = tmp_path / "t.yaml"
    p.write_bytes(src)
    assert load_topology(p).sha256 == hashlib.sha256(src).hexdigest()
    p.write_bytes(src + b"\n# a comment changes the hash\n")
    assert load_topology(p).sha256 != hashlib.sha256(src).hexdigest()


def test_override_names_the_option():
    with pytest.raises(ConfigError, match=r"command line: --gamma: must be > 0"):
        override_design(DesignSettings(), gamma=-1.0)
    s = override_design(DesignSettings(), observer_decay=1.0, paper_strict=None)
    assert s.observer_decay == 1.0 and s.paper_strict is False
    assert DesignSettings(paper_strict=True).alpha_o == 0.0
