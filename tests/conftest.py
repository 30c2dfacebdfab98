"""Shared fixtures: the command line, and small topologies built in code (constants: helpers.py)."""

from __future__ import annotations

import os

import pytest
from click.testing import CliRunner

from uuvsynth.io.config import parse_topology

from helpers import TWO_MODE_COUNTEREXAMPLE

# Every test computes afresh: results kept by earlier runs (uuvsynth.io.cache) are not reused, and none
# are kept; the cache's own tests point it at a temporary directory.
os.environ["UUVSYNTH_CACHE"] = "off"


@pytest.fixture(scope="session")
def cli():
    """``cli("design", path, "-o", out)``: the command line through click's CliRunner, arguments
    passed through ``str``; returns click's ``Result`` (``exit_code``, ``stdout``, ``stderr``)."""
    from uuvsynth.cli.commands import main

    return lambda *args: CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture
def counterexample():
    return parse_topology(TWO_MODE_COUNTEREXAMPLE, "a74.yaml")
