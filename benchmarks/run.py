"""Measure every speed and memory target of uuvsynth, each against a peer run in the same process.

    python benchmarks/run.py                       # every target (about 15 minutes on two cores)
    python benchmarks/run.py --only step_cost_4 step_cost_1000
    python benchmarks/run.py --quick               # smaller peers where a target allows it
    python benchmarks/run.py --json results.json   # also write the table as JSON

Prints one Markdown row per target: what was measured, the peer it is compared with, the ratio
(or the absolute value where the target is absolute), the target and whether it is met. Ratios
are what to compare across machines; absolute times are indicative (these machines are shared).
The README's performance table is this output.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import uuvsynth  # noqa: E402
from uuvsynth.config import parse_topology  # noqa: E402
from uuvsynth.scenario import ActuatorSettings, CommsSettings, DisturbanceTerm, SensingSettings  # noqa: E402
from uuvsynth.simulation import Run, simulate_runs  # noqa: E402

RUNS = tuple(Run(m, law) for m in ("linear", "nonlinear") for law in ("deso", "baseline"))
CURRENT = (DisturbanceTerm("constant", (0.02, 0.01, 0.01, 0.001, 0.001)),)  # the paper's grows with i


@dataclass
class Result:
    name: str
    measured: str
    peer: str
    value: float  # the ratio, or the absolute quantity for absolute targets
    unit: str
    target: str
    met: bool
    note: str = ""


TARGETS: dict[str, Callable[[argparse.Namespace], Result]] = {}


def target(fn):
    TARGETS[fn.__name__] = fn
    return fn


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def ring(n: int, pin_every: int = 10):
    doc = {"followers": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)],
           "leader": list(range(1, n + 1, pin_every)) if n > pin_every else [1]}
    return parse_topology(doc, f"ring{n}.yaml")


# --------------------------------------------------------------------------------------------------
# Issue 6: impairments must not bring back per-vehicle loops
# --------------------------------------------------------------------------------------------------


def _step_cost(top, seconds: float) -> tuple[float, float]:
    d = uuvsynth.design(top)
    ideal = replace(top.verify, duration=seconds, integrator="rk4", dt=1e-3, disturbance=CURRENT)
    impaired = replace(ideal, sensing=SensingSettings(rate=10, noise=0.02, angle_noise=0.003, latency=0.1),
                       comms=CommsSettings(rate=5, delay=0.2, loss=0.05), actuators=ActuatorSettings(preset="remus100"))
    run = lambda s: simulate_runs(top, d.analysis.graphs, d.synthesis.gains, RUNS, settings=s, record=False)  # noqa: E731
    return best_of(lambda: run(ideal)), best_of(lambda: run(impaired))


def _step_cost_result(name: str, n: int, ideal: float, impaired: float, steps: int) -> Result:
    ratio = impaired / ideal
    return Result(name, f"RK4 step, {n} followers × 4 runs, every impairment on ({impaired / steps * 1e6:.0f} µs)",
                  f"same steps idealised ({ideal / steps * 1e6:.0f} µs)", ratio, "×", "≤ 1.3×", ratio <= 1.3)


@target
def step_cost_4(args) -> Result:
    ideal, impaired = _step_cost(uuvsynth.load_topology(ROOT / "configs" / "paper_switching.yaml"), 2.0)
    return _step_cost_result("step_cost_4", 4, ideal, impaired, 2000)


@target
def step_cost_1000(args) -> Result:
    seconds = 0.3 if args.quick else 1.0
    ideal, impaired = _step_cost(ring(1000), seconds)
    return _step_cost_result("step_cost_1000", 1000, ideal, impaired, int(seconds / 1e-3))


# --------------------------------------------------------------------------------------------------
# Issue 7: deployed gains are re-certified fast
# --------------------------------------------------------------------------------------------------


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


@target
def certify_gains_throughput(args) -> Result:
    from uuvsynth.recertify import Deployed, certify_gains

    count = 2000 if args.quick else 10_000
    tops = random_connected(20, count, seed=1)
    d = uuvsynth.design(uuvsynth.load_topology(ROOT / "configs" / "paper_fixed.yaml"))
    dep = Deployed(d.synthesis.gains, 2.0, 0.5)
    certify_gains(dep, tops[:100])  # warm-up
    seconds = best_of(lambda: certify_gains(dep, tops), repeat=2)
    rate = count / seconds
    return Result("certify_gains_throughput", f"certify_gains on {count} random connected 20-follower topologies",
                  "absolute", rate, "topologies/s", "≥ 1e4 /s", rate >= 1e4, f"{seconds:.2f} s")


def _command_seconds(argv: list[str], repeat: int = 7) -> float:
    """Median wall time of a command. Bytecode caching is allowed, as for any installed package
    (pip byte-compiles numpy and scipy at install; PYTHONDONTWRITEBYTECODE would make uuvsynth alone
    recompile its modules on every run), and a first run writes the caches."""
    import os
    import subprocess

    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

    def once():
        subprocess.run(argv, check=False, capture_output=True, env=env)

    once()
    return statistics.median([best_of(once, 1) for _ in range(repeat)])


@target
def certify_gains_cli(args) -> Result:
    import tempfile

    configs = sorted(str(p) for p in (ROOT / "configs").glob("*.yaml"))
    with tempfile.TemporaryDirectory() as tmp:
        gains = Path(tmp) / "paper.gains.yaml"
        uuvsynth_cli = [sys.executable, "-m", "uuvsynth"]
        import subprocess

        subprocess.run(uuvsynth_cli + ["design", str(ROOT / "configs" / "paper_switching.yaml"), "-o", str(gains)],
                       check=True, capture_output=True)
        ours = _command_seconds(uuvsynth_cli + ["certify", "--gains", str(gains)] + configs)
    floor = _command_seconds([sys.executable, "-c", "import numpy, scipy"])
    ratio = ours / floor
    return Result("certify_gains_cli", f"`uuvsynth certify --gains` on the {len(configs)} shipped configs ({ours * 1e3:.0f} ms)",
                  f"`python -c \"import numpy, scipy\"` ({floor * 1e3:.0f} ms)", ratio, "×", "≤ 1.5×", ratio <= 1.5)


@target
def whatif_200(args) -> Result:
    from scipy.spatial import cKDTree

    from uuvsynth.recertify import Deployed
    from uuvsynth.whatif import what_if

    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 1, (200, 3))
    pairs = cKDTree(pts).query_pairs(0.225, output_type="ndarray")
    doc = {"followers": 200, "edges": [[int(i) + 1, int(j) + 1] for i, j in pairs], "leader": list(range(1, 201, 20))}
    top = parse_topology(doc, "rgg200.yaml")
    d = uuvsynth.design(top, uuvsynth.override_design(top.design, observer_decay=1.0, controller_decay=0.25))
    dep = Deployed(d.synthesis.gains, 0.5, 0.1)
    seconds = best_of(lambda: what_if(top, dep), repeat=2)
    return Result("whatif_200", f"whatif, every single failure of a 200-follower random geometric graph "
                  f"({len(pairs)} links)", "absolute", seconds, "s", "≤ 2 s", seconds <= 2.0)


# --------------------------------------------------------------------------------------------------
# Runner
# --------------------------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=sorted(TARGETS), help="run these targets only")
    ap.add_argument("--quick", action="store_true", help="smaller peers where a target allows it")
    ap.add_argument("--json", type=Path, help="write the results here")
    args = ap.parse_args()
    results = []
    print("| target | measured | peer | value | target | met |")
    print("|---|---|---|---|---|---|")
    for name in args.only or TARGETS:
        r = TARGETS[name](args)
        results.append(r)
        note = f" ({r.note})" if r.note else ""
        print(f"| {r.name} | {r.measured}{note} | {r.peer} | {r.value:.3g} {r.unit} | {r.target} | "
              f"{'yes' if r.met else 'NO'} |", flush=True)
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in results], indent=2) + "\n")


if __name__ == "__main__":
    main()
