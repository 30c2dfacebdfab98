"""Topology loading (SPEC B1): accepted forms, and every rejection as one line with file and path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uuvsynth.errors import ConfigError
from uuvsynth.io.config import DesignSettings, load_topology, override_design, parse_topology

from helpers import BAD, CONFIGS

BAD_FILES = sorted(BAD.glob("*.yaml"))


def expected_path(path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name} must start with '# expect: <yaml path>'"
    return first.removeprefix("# expect: ")


def test_corpus_is_large_enough():
    # Every rejection listed in SPEC B1 has at least one file; keep the corpus from shrinking unseen.
    assert len(BAD_FILES) >= 40


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_bad_file_one_line_exit_2_no_output(path, tmp_path, cli):
    out = tmp_path / "gains.yaml"
    result = cli("design", path, "-o", out)
    assert result.exit_code == 2, result.output
    err = result.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in result.output + result.stderr
    assert str(path) in err  # names the file
    assert f": {expected_path(path)}" in err  # names the YAML path
    assert result.stdout == ""
    assert list(tmp_path.iterdir()) == []  # no output file, not even a temporary one


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_certify_reports_bad_file_without_traceback(path, cli):
    result = cli("certify", path)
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


def test_override_names_the_setting_and_the_cli_names_its_flag(cli, tmp_path):
    """The library's error names the YAML path of the setting; the command line, which knows which
    option the user typed, names its flag instead."""
    with pytest.raises(ConfigError, match=r"command line: design.gamma: must be > 0"):
        override_design(DesignSettings(), gamma=-1.0)
    r = cli("design", CONFIGS / "paper_fixed.yaml", "--gamma", "-1", "-o", tmp_path / "g.yaml")
    assert r.exit_code == 2 and r.stderr.strip() == "uuvsynth: error: command line: --gamma: must be > 0, got -1.0"
    s = override_design(DesignSettings(), observer_decay=1.0, paper_strict=None)
    assert s.observer_decay == 1.0 and s.paper_strict is False
    assert DesignSettings(paper_strict=True).alpha_o == 0.0


# --------------------------------------------------------------------------------------------------
# YAML 1.2 numbers, everywhere a number goes
# --------------------------------------------------------------------------------------------------

BASE = """followers: [F1, F2, F3, F4]
modes:
  G1: {{edges: [[F1, F2, {w}], [F2, F3], [F3, F4]], leader: {{F1: {b}}}}}
  G2: {{edges: [[F1, F2]], leader: [F1]}}
schedule: {{sequence: [G1, G2], dwell: [{dwell}, 0.5]}}
formation: {{F2: [{x}, 5, 0, 0, 0]}}
design: {{observer_decay: {ao}, controller_decay: {ac}, gamma: {gamma}, tolerance: {tol}}}
verify:
  duration: {duration}
  dt: {dt}
  record_dt: {rdt}
  seed: {seed}
  uncertainty: {unc}
  leader: {{start: [{ls}, 5, 5, 0, 0], velocity: [{lv}, 0.3, 0.05, 0, 0.02]}}
  start: {{spread: {spread}, yaw: {yaw}}}
  disturbance:
    - {{type: step, time: {ts}, value: [{dv}, 0, 0, 0, 0]}}
    - {{type: sinusoid, value: [0.1, 0, 0, 0, 0], frequency: {freq}, phase: {phase}}}
  sensing: {{rate: {srate}, noise: {noise}, angle_noise: {anoise}, latency: {lat}}}
  comms: {{rate: {crate}, delay: {delay}, loss: {loss}}}
  actuators: {{limits: [{lim}, 2, 3, 2, 1.5], time_constant: {tc}, accel_limit: {al}}}
  thresholds: {{e_p: {ep}, e_v: {ev}, e_d: {ed}, baseline_ratio: {br}, saturation_fraction: {sf}}}
"""
# every numeric field, written the way YAML 1.1 reads as a string: exponent without a dot or sign
LITERALS = dict(w="2e-1", b="2E+0", dwell="1e0", x="-5e0", ao="1.5e0", ac="2e-1", gamma="1e1", tol="1e-9",
                duration="1.2e1", dt="1e-3", rdt="2e-2", seed="3e0", unc="1.1e0", ls="5e0", lv="5e-1", spread="1e0",
                yaw="1e-1", ts="2e0", dv="1e-1", freq="5e-1", phase="-2e-1", srate="1e1", noise="2e-2",
                anoise="3e-3", lat="1e-1", crate="5e0", delay="2e-1", loss="5e-2", lim="6e1", tc="1e-1", al="3e-2",
                ep="5e-2", ev="5e-2", ed="1e-1", br="5e0", sf="2.5e-1")


def test_every_numeric_field_reads_yaml_12_floats(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(BASE.format(**LITERALS))
    top = load_topology(p)
    v = float
    s = top.verify
    got = dict(w=top.modes[0].edges[0][2], b=top.modes[0].pins[0][1], dwell=top.schedule.dwell[0],
               x=top.formation[1][0], ao=top.design.observer_decay, ac=top.design.controller_decay,
               gamma=top.design.gamma, tol=top.design.tolerance, duration=s.duration, dt=s.dt, rdt=s.record_dt,
               seed=s.seed, unc=s.uncertainty, ls=s.leader.start[0], lv=s.leader.velocity[0], spread=s.start.spread,
               yaw=s.start.yaw, ts=s.disturbance[0].time, dv=s.disturbance[0].value[0], freq=s.disturbance[1].frequency,
               phase=s.disturbance[1].phase, srate=s.sensing.rate, noise=s.sensing.noise,
               anoise=s.sensing.angle_noise, lat=s.sensing.latency, crate=s.comms.rate, delay=s.comms.delay,
               loss=s.comms.loss, lim=s.actuators.limits[0], tc=s.actuators.time_constant[0],
               al=s.actuators.accel_limit[0], ep=s.thresholds.e_p, ev=s.thresholds.e_v, ed=s.thresholds.e_d,
               br=s.thresholds.baseline_ratio, sf=s.thresholds.saturation_fraction)
    assert set(got) == set(LITERALS)
    for key, literal in LITERALS.items():
        assert got[key] == v(literal), key
    assert isinstance(s.seed, int)


@pytest.mark.parametrize("text", ["1e-3", "1.0e6", "1E+3", "-2e-1", "6.02E23", ".5e1"])
def test_yaml_12_float_forms(text):
    from uuvsynth.io.yamlio import parse_yaml

    assert parse_yaml(f"x: {text}", "t.yaml") == {"x": float(text)}
    assert parse_yaml("x: 10", "t.yaml") == {"x": 10} and isinstance(parse_yaml("x: 10", "t.yaml")["x"], int)


@pytest.mark.parametrize("text,expected", [("1e", "the string '1e'"), ("1.2.3", "the string '1.2.3'"),
                                           ("fast", "the string 'fast'"), ("'1e-3'", "the string '1e-3'")])
def test_strings_that_are_not_numbers_still_fail(tmp_path, text, expected):
    p = tmp_path / "t.yaml"
    p.write_text(f"followers: 2\nedges: [[1, 2]]\nleader: [1]\nverify: {{dt: {text}}}\n")
    with pytest.raises(ConfigError, match=rf"verify.dt: expected a number, got {expected}"):
        load_topology(p)


def test_gains_files_read_yaml_12_floats(tmp_path, cli):
    from uuvsynth.study.gains import read_gains

    text = (CONFIGS / "paper_fixed.yaml").read_text()
    src = tmp_path / "t.yaml"
    src.write_text(text)
    gains = tmp_path / "g.yaml"
    assert cli("design", src, "-o", gains).exit_code == 0
    doc = gains.read_text().replace("L_s: [", "L_s: [5e1, 2e2, 2.7e2] #", 1)
    gains.write_text(doc)
    g = read_gains(gains)
    np.testing.assert_array_equal(g.deployed.gains.L_s, [50.0, 200.0, 270.0])


def test_sizes_the_machine_cannot_hold_are_refused_at_once(tmp_path, cli):
    import time

    p = tmp_path / "huge.yaml"
    p.write_text("followers: 100000000\nedges: [[1, 2]]\nleader: [1]\n")
    start = time.perf_counter()
    r = cli("design", p)
    assert time.perf_counter() - start < 2.0  # refused before any work, on any machine
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "followers: a topology of 100,000,000 followers" in r.stderr and "GB, more than the" in r.stderr
    p.write_text("followers: 2\nedges: [[1, 2]]\nleader: [1]\nverify: {duration: 1e6}\n")
    r = cli("verify", p)
    assert r.exit_code == 2
    assert ("verify.duration: 1e+06 s at dt = 0.001 s is 1e+09 time steps, "
            "more than the 2e+07") in r.stderr
