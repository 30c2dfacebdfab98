"""Speed of the in-process design + certificate on the shipped configs (target: well under 100 ms).

Prints, per config, the median time of analyse / synthesise / certify and the ratio of the whole
design to a baseline measured in the same process: solving the same two Riccati equations with
``scipy.linalg.solve_continuous_are`` (what the LMIs reduce to). The ratio is what to compare across
machines; the absolute milliseconds depend on this one.

    python benchmarks/bench_design.py [--repeat 20]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from uuvsynth.certificate import certify
from uuvsynth.config import load_topology
from uuvsynth.spectra import analyze, check_assumptions
from uuvsynth.synthesis import A_0s, A_s, B_0s, C_s, synthesize

ROOT = Path(__file__).resolve().parents[1]


def median_time(fn, repeat: int) -> float:
    fn()  # warm-up: compiles the cvxpy problems once per process, as a long-running user would
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def baseline(lam: float, alpha_o: float, alpha_c: float, gamma: float) -> None:
    sla.solve_continuous_are((A_s + alpha_o * np.eye(3)).T, C_s.T, gamma * np.eye(3), np.array([[1 / (2 * lam)]]))
    sla.solve_continuous_are(A_0s + alpha_c * np.eye(2), B_0s, gamma * np.eye(2), np.array([[1 / (2 * lam)]]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    print(f"{'config':28s} {'analyse':>9s} {'synth':>9s} {'certify':>9s} {'total':>9s} {'ARE base':>9s} {'ratio':>7s}")
    for path in sorted((ROOT / "configs").glob("*.yaml")):
        top = load_topology(path)
        a = analyze(top)
        if not a.assumption.holds:
            continue
        check_assumptions(a)
        s = top.design
        syn = synthesize(a.lambda0, s, top.switching)
        t_an = median_time(lambda: analyze(top), args.repeat)
        t_syn = median_time(lambda: synthesize(a.lambda0, s, top.switching), args.repeat)
        t_cert = median_time(lambda: certify(a, syn), args.repeat)
        t_base = median_time(lambda: baseline(a.lambda0, s.alpha_o, s.alpha_c, s.gamma), args.repeat)
        total = t_an + t_syn + t_cert
        print(f"{path.name:28s} {t_an*1e3:8.2f}ms {t_syn*1e3:8.2f}ms {t_cert*1e3:8.2f}ms {total*1e3:8.2f}ms "
              f"{t_base*1e3:8.3f}ms {total/t_base:7.0f}x")


if __name__ == "__main__":
    main()
