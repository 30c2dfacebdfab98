"""Speed of the closed-loop simulation (target: the paper scenario in seconds; 1,000 vehicles run).

Measures, in one process:

* the paper scenario (4 followers, both models, DESO and comparison law) as one batched
  integration, against the baseline of the same four runs integrated one at a time;
* the cost of one RK4 step for a ring of 1,000 followers (sparse H) against 4 followers.

    python benchmarks/bench_simulate.py [--duration 30]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from uuvsynth.certificate import design
from uuvsynth.config import load_topology, parse_topology
from uuvsynth.scenario import VerifySettings
from uuvsynth.simulation import Run, simulate, simulate_runs

ROOT = Path(__file__).resolve().parents[1]
RUNS = tuple(Run(m, law) for m in ("linear", "nonlinear") for law in ("deso", "baseline"))


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds of the paper scenario")
    args = ap.parse_args()

    top = load_topology(ROOT / "configs" / "paper_switching.yaml")
    d = design(top)
    s = VerifySettings(duration=args.duration)
    g, gains = d.analysis.graphs, d.synthesis.gains
    batched = timed(lambda: simulate_runs(top, g, gains, RUNS, settings=s))
    separate = timed(lambda: [simulate(top, g, gains, model=r.model, law=r.law, settings=s) for r in RUNS])
    steps = s.duration / s.dt
    print(f"paper scenario, {args.duration:g} s at dt = {s.dt:g} s, 4 runs:")
    print(f"  batched   {batched:7.2f} s   ({batched / steps * 1e6:6.1f} µs per step)")
    print(f"  separate  {separate:7.2f} s   (baseline)   ratio batched/separate = {batched / separate:.2f}")

    short = VerifySettings(duration=0.5, dt=1e-3)
    for n in (4, 1000):
        doc = {"followers": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)],
               "leader": list(range(1, n + 1, 10)) if n > 10 else [1]}
        ring = parse_topology(doc, f"ring{n}.yaml")
        dr = design(ring)
        t = timed(lambda: simulate_runs(ring, dr.analysis.graphs, dr.synthesis.gains, RUNS, settings=short))
        per_step = t / (short.duration / short.dt)
        if n == 4:
            base = per_step
        print(f"  ring of {n:5d}: {per_step * 1e6:8.1f} µs per step, 4 runs   ratio to 4 followers = {per_step / base:6.1f}")


if __name__ == "__main__":
    main()
