"""What the benchmarks share: the result of a target, the registry the runner reads, timings, and
the fleets more than one subject builds.

A subject module (``graph``, ``certificate``, ``network``, ``sim``, ``study``) registers its
targets with :func:`target`; ``run.py`` imports them and runs them in its own order.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import uuvsynth  # noqa: E402
from uuvsynth.io.config import parse_topology  # noqa: E402


@dataclass
class Result:
    name: str
    measured: str
    peer: str
    value: float | None  # the ratio, or the absolute quantity for absolute targets; None: not measured
    unit: str
    target: str
    met: bool
    note: str = ""


TARGETS: dict[str, Callable[[argparse.Namespace], Result]] = {}


def target(fn):
    """Register ``fn(args) -> Result`` as the target of its name."""
    TARGETS[fn.__name__] = fn
    return fn


def best_of(fn, repeat: int = 3) -> float:
    """The shortest wall time (s) of ``repeat`` calls of ``fn``."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def command_seconds(argv: list[str], repeat: int = 7) -> float:
    """Median wall time of a command. Bytecode caching is allowed, as for any installed package
    (pip byte-compiles numpy and scipy at install; PYTHONDONTWRITEBYTECODE would make uuvsynth alone
    recompile its modules on every run), and a first run writes the caches."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

    def once():
        subprocess.run(argv, check=False, capture_output=True, env=env)

    once()
    return statistics.median([best_of(once, 1) for _ in range(repeat)])


def child(argv: list[str], exit_code: int = 0) -> tuple[float, float]:
    """Wall time (s) and peak resident memory (GB) of a command in a fresh process, which must
    end with ``exit_code``."""
    code = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
            "rc = subprocess.run(sys.argv[2:], capture_output=True).returncode; "
            "assert rc == int(sys.argv[1]), f'exit {rc}'; "
            "print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code, str(exit_code), *argv], check=True, capture_output=True,
                         text=True).stdout.split()
    return float(out[0]), float(out[1]) / 2**20


def ring(n: int, pin_every: int = 10):
    """A ring of ``n`` followers; followers 1, 1 + ``pin_every``, … pinned (follower 1 alone when ``n ≤ pin_every``)."""
    doc = {"followers": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)],
           "leader": list(range(1, n + 1, pin_every)) if n > pin_every else [1]}
    return parse_topology(doc, f"ring{n}.yaml")


def random_connected(n: int, count: int, seed: int):
    """``count`` random connected topologies of ``n`` followers: a random spanning tree plus extra
    links, one to three pinned followers."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        order = rng.permutation(n)
        edges = {tuple(sorted((int(order[i]), int(order[rng.integers(i)])))) for i in range(1, n)}
        extra = rng.integers(0, n, size=(n, 2))
        edges |= {tuple(sorted(map(int, e))) for e in extra if e[0] != e[1]}
        pins = sorted(set(rng.integers(0, n, size=rng.integers(1, 4)).tolist()))
        doc = {"followers": n, "edges": [[i + 1, j + 1] for i, j in sorted(edges)], "leader": [p + 1 for p in pins]}
        out.append(parse_topology(doc, f"random{k}.yaml"))
    return out


def realistic():
    """The realistic 4-follower network (configs/paper_switching_remus100.yaml): its topology,
    graphs and designed gains, deployed."""
    from uuvsynth.certificate.recertify import Deployed

    top = uuvsynth.load_topology(ROOT / "configs" / "paper_switching_remus100.yaml")
    d = uuvsynth.design(top)
    return top, d.analysis.graphs, Deployed(d.synthesis.gains, 0.0, 0.0)


def slow_gains(lambda0: float):
    """Gains with controller poles at −0.5 1/s and observer poles at −0.2 1/s at ``lambda0``
    (both laws alike): certified on the realistic network."""
    from uuvsynth.lmi.channel import Gains

    K = np.array([-0.25, -1.0]) / lambda0  # (s + 0.5)² = s² − λ₀ (k₂ s + k₁)
    return Gains(np.array([0.6, 0.12, 0.008]) / lambda0, K, K)  # (s + 0.2)³ = s³ + λ₀ (l₁ s² + l₂ s + l₃)
