"""Shared fixtures: paths of the shipped configs and small topologies built in code."""

from __future__ import annotations

from pathlib import Path

import pytest

from uuvsynth.config import parse_topology

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
EXAMPLES = ROOT / "examples"
BAD = Path(__file__).resolve().parent / "bad_configs"
DATA = Path(__file__).resolve().parent / "data"

# A74: jointly connected (leader → 1 in A, 1–2 in B), no mode connected on its own.
TWO_MODE_COUNTEREXAMPLE = {
    "name": "a74-counterexample",
    "followers": [1, 2],
    "modes": {"A": {"leader": [1]}, "B": {"edges": [[1, 2]]}},
    "schedule": {"sequence": ["A", "B"], "dwell": 0.5, "order": "cyclic"},
}


@pytest.fixture
def counterexample():
    return parse_topology(TWO_MODE_COUNTEREXAMPLE, "a74.yaml")


def with_dwell(doc: dict, dwell) -> dict:
    return {**doc, "schedule": {**doc["schedule"], "dwell": dwell}}
