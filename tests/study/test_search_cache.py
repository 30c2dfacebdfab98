"""The network search's result is reused when the file and the search have not changed (uuvsynth.io.cache),
and computed afresh when either has."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import pytest

from uuvsynth.io import cache
from uuvsynth.io.config import load_topology
from uuvsynth.study.netdesign import design_for_network

from helpers import ROOT

SMALL = ROOT / "tests" / "data" / "for_network_small.yaml"


@pytest.fixture
def kept(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache"


def same(a, b) -> bool:
    return (a.chosen.params == b.chosen.params and np.array_equal(a.gains.L_s, b.gains.L_s)
            and np.array_equal(a.gains.K_s, b.gains.K_s) and a.certificate == b.certificate
            and [c.status for c in a.candidates] == [c.status for c in b.candidates])


@pytest.mark.slow
def test_a_search_is_reused_only_for_the_same_file_and_search(kept, tmp_path):
    top = load_topology(SMALL)
    first = design_for_network(top, budget=30)
    assert not first.reused and len(list(kept.rglob("*.pickle"))) == 1
    again = design_for_network(top, budget=30)
    assert again.reused and same(again, first) and again.analysis is not first.analysis
    # another budget, another design setting, another file's bytes: searched again
    assert not design_for_network(top, budget=31).reused
    assert not design_for_network(replace(top, design=replace(top.design, gamma=0.5)), budget=30).reused
    copy = tmp_path / "small.yaml"
    copy.write_bytes(SMALL.read_bytes() + b"\n# changed\n")
    assert not design_for_network(load_topology(copy), budget=30).reused


def test_a_damaged_or_foreign_entry_is_recomputed(kept):
    key = {"topology": "x", "budget": 1.0}
    cache.store("probe", key, {"value": 1})
    assert cache.load("probe", key) == {"value": 1}
    assert cache.load("probe", {**key, "budget": 2.0}) is None
    (entry,) = kept.rglob("*.pickle")
    entry.write_bytes(b"not a pickle")
    assert cache.load("probe", key) is None
    entry.write_bytes(pickle.dumps(["something else"]))
    assert cache.load("probe", key) == ["something else"]  # the caller checks the type it gets


def test_the_cache_can_be_off(monkeypatch, tmp_path):
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    cache.store("probe", {"k": 1}, 1)
    assert cache.load("probe", {"k": 1}) is None and cache.cache_dir() is None
