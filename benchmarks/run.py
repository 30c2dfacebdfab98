"""Measure every speed and memory target of uuvsynth, each against a peer run in the same process.

    python benchmarks/run.py                       # every target (about 15 minutes on two cores)
    python benchmarks/run.py --only step_cost_4 step_cost_1000
    python benchmarks/run.py --quick               # smaller peers where a target allows it
    python benchmarks/run.py --json results.json   # also write the results as JSON
    python benchmarks/run.py --markdown results.json > docs/performance.md   # render, without running

Prints one Markdown row per target: what was measured, the peer it is compared with, the ratio
(or the absolute value where the target is absolute), the target and whether it is met. Ratios
are what to compare across machines; absolute times are indicative (these machines are shared).
The documentation's performance page is the ``--markdown`` rendering of a results file, never a
hand-maintained table.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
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
from uuvsynth.io.config import parse_topology  # noqa: E402
from uuvsynth.io.scenario import ActuatorSettings, CommsSettings, DisturbanceTerm, SensingSettings  # noqa: E402
from uuvsynth.sim.simulation import Run, simulate_runs  # noqa: E402

RUNS = tuple(Run(m, law) for m in ("linear", "nonlinear") for law in ("deso", "baseline"))
CURRENT = (DisturbanceTerm("constant", (0.02, 0.01, 0.01, 0.001, 0.001)),)  # the paper's grows with i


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
    from uuvsynth.certificate.recertify import Deployed, certify_gains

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
    return Result("certify_gains_cli",
                  f"`uuvsynth certify --gains` on the {len(configs)} shipped configs ({ours * 1e3:.0f} ms)",
                  f"`python -c \"import numpy, scipy\"` ({floor * 1e3:.0f} ms)", ratio, "×", "≤ 1.5×", ratio <= 1.5)


@target
def whatif_200(args) -> Result:
    from scipy.spatial import cKDTree

    from uuvsynth.certificate.recertify import Deployed
    from uuvsynth.study.whatif import what_if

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


@target
def whatif_redesign_ring40(args) -> Result:
    """One synthesis per distinct λ0 against the peer the user would run: `design` per failure."""
    from uuvsynth.study.whatif import failures_of, what_if_redesign, without

    top = ring(40, pin_every=20)
    uuvsynth.design(top)  # compile the LMIs once, outside both timings
    w = what_if_redesign(top)
    seconds = best_of(lambda: what_if_redesign(top), repeat=2)
    peer = best_of(lambda: [uuvsynth.design(without(top, (f,))) for f in failures_of(top)], repeat=2)
    ratio = seconds / peer
    return Result("whatif_redesign_ring40", f"whatif --redesign, ring of 40 pinned twice ({len(w.singles)} failures, "
                  f"{w.designs} syntheses): {seconds:.2f} s", f"`design` per failure ({peer:.2f} s)", ratio, "×",
                  "≤ 0.5×", ratio <= 0.5)


# --------------------------------------------------------------------------------------------------
# Issue 8: scale
# --------------------------------------------------------------------------------------------------


def _child(argv: list[str], exit_code: int = 0) -> tuple[float, float]:
    """Wall time (s) and peak resident memory (GB) of a command in a fresh process, which must
    end with ``exit_code``."""
    import subprocess

    code = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
            "rc = subprocess.run(sys.argv[2:], capture_output=True).returncode; "
            "assert rc == int(sys.argv[1]), f'exit {rc}'; "
            "print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code, str(exit_code), *argv], check=True, capture_output=True,
                         text=True).stdout.split()
    return float(out[0]), float(out[1]) / 2**20


def _dense_peer(n: int) -> float:
    """Seconds of dense eigvalsh on an n-node structure matrix (the path sparse spectra replace)."""
    from uuvsynth.graph.topology import topology_graphs

    H = topology_graphs(ring(n))[0].dense_H()
    return best_of(lambda: np.linalg.eigvalsh(H), repeat=1)


def _shift_invert_lowest(H) -> tuple[float, float]:
    """λ_min of a sparse SPD H by shift-invert Lanczos (the reference, which proves nothing) and
    its seconds."""
    from scipy.sparse.linalg import eigsh

    t = time.perf_counter()
    lam = float(eigsh(H.tocsc(), k=1, sigma=0, which="LM", return_eigenvectors=False)[0])
    return lam, time.perf_counter() - t


def _design_100k(name: str, path: Path, what: str) -> Result:
    """`uuvsynth design` in a fresh process (time, peak memory), and its λ0 against shift-invert
    Lanczos on the whole H (every component is pinned: reach_all)."""
    import tempfile

    import scipy.sparse as sp
    import yaml

    from uuvsynth.graph.topology import topology_graphs

    with tempfile.TemporaryDirectory() as tmp:
        seconds, gb = _child([sys.executable, "-m", "uuvsynth", "design", str(path), "-o", str(Path(tmp) / "g.yaml")])
        lambda0 = yaml.safe_load((Path(tmp) / "g.yaml").read_text())["lambda0"]
    true, _ = _shift_invert_lowest(sp.csr_matrix(topology_graphs(uuvsynth.load_topology(path))[0].H))
    gap = (true - lambda0) / true
    return Result(name, f"`uuvsynth design {path.relative_to(ROOT)}` ({what}), peak {gb:.2f} GB; λ0 = {lambda0:.7g}, "
                  f"shift-invert Lanczos {true:.7g}: {gap:.1e} below", "absolute", seconds, "s",
                  "≤ 15 s, ≤ 2 GB, λ0 ≤ true and ≥ (1 − 1e-6) true", seconds <= 15 and gb <= 2 and 0 <= gap <= 1e-6)


@target
def design_rgg_100k(args) -> Result:
    return _design_100k("design_rgg_100k", ROOT / "examples/scale/acoustic_100k.yaml",
                        "10⁵ followers, 2 km × 2 km × 500 m, mean degree ≈ 9, 1 % pinned")


@target
def design_rgg_100k_cube(args) -> Result:
    return _design_100k("design_rgg_100k_cube", ROOT / "examples/scale/acoustic_100k_cube.yaml",
                        "issue 15: 10⁵ followers in a 1 km cube, mean degree ≈ 8, 1 % pinned")


@target
def lambda_min_rgg(args) -> Result:
    """Verified λ_min of random-geometric fleets, 2-D and 3-D, mean degree 4–16, against
    shift-invert Lanczos: every bound within 1e-6 below, time as a ratio to the reference."""
    import scipy.sparse as sp

    from uuvsynth.graph.spectra import extreme_eigenvalues
    from uuvsynth.graph.topology import topology_graphs

    n = 20_000 if args.quick else 100_000
    ratios, gaps = [], []
    for dim in (2, 3):
        for degree in (4, 8, 16):
            ball = np.pi if dim == 2 else 4 * np.pi / 3
            top = parse_topology({"followers": n, "generate": {
                "graph": "random-geometric", "range": float((degree / (n * ball)) ** (1 / dim)), "box": [1.0] * dim,
                "seed": 1, "pins": {"every": 100, "reach_all": True}}}, "rgg.yaml")
            g = topology_graphs(top)[0]
            c = max(g.components, key=lambda c: c.size)
            H = sp.csr_matrix(g.H)[c.nodes][:, c.nodes]
            t = time.perf_counter()
            low, _ = extreme_eigenvalues(H, True)
            seconds = time.perf_counter() - t
            true, reference = _shift_invert_lowest(H)
            ratios.append(seconds / reference)
            gaps.append((true - low) / true)
    return Result("lambda_min_rgg", f"verified λ_min of the largest component of random-geometric fleets of {n:,} "
                  f"(2-D and 3-D × mean degree 4, 8, 16; 1 % pinned): gaps below the reference "
                  f"{min(gaps):.1e}…{max(gaps):.1e}; time ratios {', '.join(f'{r:.2g}' for r in ratios)}",
                  "shift-invert Lanczos (MMD LU) on the same matrix", max(ratios), "× (worst)",
                  "every gap in [0, 1e-6]; ≤ 3× the reference", max(ratios) <= 3 and all(0 <= g <= 1e-6 for g in gaps))


@target
def lambda_min_1e6(args) -> Result:
    import scipy.sparse as sp

    from uuvsynth.graph.spectra import extreme_eigenvalues

    n = 200_000 if args.quick else 1_000_000
    top = parse_topology({"followers": n, "generate": {"graph": "erdos-renyi", "mean_degree": 8, "seed": 1,
                                                       "pins": {"every": 100, "reach_all": True}}}, "er.yaml")
    from uuvsynth.graph.topology import topology_graphs

    g = topology_graphs(top)[0]
    c = max(g.components, key=lambda c: c.size)
    H = sp.csr_matrix(g.H)[c.nodes][:, c.nodes]
    seconds = best_of(lambda: extreme_eigenvalues(H, True), repeat=1)
    peer = _dense_peer(3000)
    return Result("lambda_min_1e6", f"λ_min and λ_max of the sparse H of an Erdős–Rényi graph, {c.size:,} nodes "
                  "(mean degree 8, 1 % pinned), Lanczos + verified (M-matrix) bound", f"dense eigvalsh at 3,000 nodes: "
                  f"{peer:.1f} s", seconds, "s", "≤ 10 s", seconds <= 10)


@target
def monodromy_2000(args) -> Result:
    top = uuvsynth.load_topology(ROOT / "examples/scale/dropout_2000.yaml")
    t = time.perf_counter()
    d = uuvsynth.design(top)
    seconds = time.perf_counter() - t
    return Result("monodromy_2000", "design + certificate (modal Arnoldi monodromy) of "
                  "examples/scale/dropout_2000.yaml, 2 modes, 2,000 followers", "absolute (dense 6000 × 6000 expm "
                  "per mode was the old path: 21 s at 1,000)", seconds, "s", "≤ 30 s",
                  seconds <= 30 and d.certificate.certified)


# --------------------------------------------------------------------------------------------------
# Issue 15: switching schedules are decided fast, certifiable or not, hints included
# --------------------------------------------------------------------------------------------------


def _schedule(name: str, path: Path, exit_code: int, what: str) -> Result:
    """`uuvsynth design` of a 2-mode schedule in a fresh process, against its monodromy alone."""
    import tempfile

    from uuvsynth.graph.spectra import analyze
    from uuvsynth.lmi.synthesis import synthesize

    with tempfile.TemporaryDirectory() as tmp:
        seconds, gb = _child([sys.executable, "-m", "uuvsynth", "design", str(path), "-o", str(Path(tmp) / "g.yaml")],
                             exit_code)
    top = uuvsynth.load_topology(path)
    a = analyze(top)
    syn = synthesize(a.lambda0, top.design, switching=True)
    mono = best_of(lambda: uuvsynth.monodromy(a, syn.L_s, syn.K_s), 1)
    return Result(name, f"`uuvsynth design {path.relative_to(ROOT)}` ({what}, exit {exit_code}, hints included), "
                  f"peak {gb:.2f} GB", f"its monodromy alone in process ({mono:.1f} s)", seconds, "s",
                  "≤ 30 s, ≤ 2 GB", seconds <= 30 and gb <= 2)


@target
def schedule_200_uncertifiable(args) -> Result:
    return _schedule("schedule_200_uncertifiable", ROOT / "examples/scale/grid_dropout_200_uncertifiable.yaml", 1,
                     "200 followers, ρ_obs ≈ 1.5, dense monodromy")


@target
def schedule_200_certifiable(args) -> Result:
    return _schedule("schedule_200_certifiable", ROOT / "examples/scale/grid_dropout_200_certifiable.yaml", 0,
                     "200 followers, dense monodromy")


@target
def schedule_2000_uncertifiable(args) -> Result:
    return _schedule("schedule_2000_uncertifiable", ROOT / "examples/scale/grid_dropout_2000_uncertifiable.yaml", 1,
                     "2,000 followers, ρ_obs ≈ 1.5, modal Arnoldi")


@target
def schedule_2000_certifiable(args) -> Result:
    return _schedule("schedule_2000_certifiable", ROOT / "examples/scale/dropout_2000.yaml", 0,
                     "2,000 followers, modal Arnoldi")


@target
def verify_paper(args) -> Result:
    from uuvsynth.study.verification import run_metrics

    path = ROOT / "configs" / "paper_switching.yaml"
    seconds, _ = _child([sys.executable, "-m", "uuvsynth", "verify", str(path)])
    top = uuvsynth.load_topology(path)
    d = uuvsynth.design(top)
    runs = tuple(Run(m, law) for m in ("linear", "nonlinear") for law in ("deso", "baseline"))
    auto = simulate_runs(top, d.analysis.graphs, d.synthesis.gains, runs, record=False)
    fine = simulate_runs(top, d.analysis.graphs, d.synthesis.gains, runs, record=False,
                         settings=replace(top.verify, integrator="rk4", dt=1e-4))
    worst = max(abs(getattr(run_metrics(a), k) / getattr(run_metrics(f), k) - 1)
                for a, f in zip(auto, fine) for k in ("e_p", "e_v", "peak_u"))
    return Result("verify_paper", f"`uuvsynth verify configs/paper_switching.yaml` (both models + baseline); "
                  f"metrics within {worst:.1e} relative of RK4 at dt = 1e-4", "absolute", seconds, "s",
                  "≤ 5 s and ≤ 1e-3", seconds <= 5 and worst <= 1e-3)


def _linear_fleet(n: int, seconds: float, pin_every: int = 10):
    """A pinned ring on the double integrator under a constant current: our integrator's final
    state, and the same cascade (59)/(61) as a sparse linear system for solve_ivp and expm_multiply."""
    import scipy.sparse as sp

    from uuvsynth.graph.topology import topology_graphs
    from uuvsynth.lmi.channel import B_0s, controller_parts, error_operator, observer_parts

    top = ring(n, pin_every)
    d = uuvsynth.design(top)
    s = replace(top.verify, duration=seconds, record_dt=seconds, disturbance=CURRENT, model="linear", baseline=False)
    run = lambda: simulate_runs(top, d.analysis.graphs, d.synthesis.gains, (Run("linear", "deso"),), settings=s)[0]  # noqa: E731
    H = sp.csr_matrix(topology_graphs(top)[0].H)
    L_s, K_s = d.synthesis.L_s, d.synthesis.K_s
    Gamma, Pi = np.array([[0.0, 0.0, 1.0]]), np.eye(2, 3)
    F = sp.bmat([[error_operator(H, *observer_parts(L_s)), None],
                 [error_operator(H, B_0s @ Gamma, -B_0s @ K_s[None, :] @ Pi),
                  error_operator(H, *controller_parts(K_s))]], format="csr")
    tr = run()
    r = np.array(top.formation)
    z0, z1 = [], []
    for c in range(5):  # channel by channel, from the recorded start and end
        e = np.zeros((n, 3))
        e[:, 2] = CURRENT[0].value[c]
        eps = np.c_[tr.p[0, :, c] - tr.p0[0, c] - r[:, c], -np.full(n, tr.v0[0, c])]
        z0.append(np.r_[e.ravel(), eps.ravel()])
        e1 = np.c_[tr.p[-1, :, c] - tr.x_hat[-1, :, c, 0], tr.v[-1, :, c] - tr.x_hat[-1, :, c, 1],
                   tr.d[-1, :, c] - tr.x_hat[-1, :, c, 2]]
        eps1 = np.c_[tr.p[-1, :, c] - tr.p0[-1, c] - r[:, c], tr.v[-1, :, c] - tr.v0[-1, c]]
        z1.append(np.r_[e1.ravel(), eps1.ravel()])
    return run, F, np.array(z0).T, np.array(z1).T


@target
def linear_1000_vs_solve_ivp(args) -> Result:
    from scipy.integrate import solve_ivp
    from scipy.sparse.linalg import expm_multiply

    T = 10.0
    run, F, z0, ours = _linear_fleet(1000, T)
    reference = expm_multiply(F * T, z0)
    ivp = lambda: solve_ivp(lambda t, z: (F @ z.reshape(-1, 5)).ravel(), (0, T), z0.ravel(), method="RK45",  # noqa: E731
                            rtol=1e-6, atol=1e-9 * np.abs(z0).max())
    t_ours, t_ivp = best_of(run, 2), best_of(ivp, 2)
    theirs = ivp().y[:, -1].reshape(-1, 5)
    err = lambda z: float(np.linalg.norm(z - reference) / np.linalg.norm(reference))  # noqa: E731
    ratio = t_ours / t_ivp
    return Result("linear_1000_vs_solve_ivp", f"linear fleet, 1,000 followers, 10 s, default integrator "
                  f"({t_ours:.2f} s, final state {err(ours):.1e} relative of expm)",
                  f"solve_ivp RK45 rtol 1e-6 on the same cascade as a sparse system ({t_ivp:.2f} s, "
                  f"{err(theirs):.1e})", ratio, "×", "≤ 1/3 and ≤ 1e-6", ratio <= 1 / 3 and err(ours) <= 1e-6)


@target
def linear_10k(args) -> Result:
    """10⁴ followers over 10 s: exact (the Chebyshev series in H, no eigenvectors) against today's
    path before it (beyond the old EXACT_LIMIT = 2000: RK4 auto), which also checks the two agree."""
    run, _, _, _ = _linear_fleet(10_000, 10.0)
    t = time.perf_counter()
    ours = run()
    seconds = time.perf_counter() - t
    peer = "absolute"
    if not args.quick:  # today's path takes 44 s on the idle machine
        t = time.perf_counter()
        theirs = _todays_path(run)
        rk4 = time.perf_counter() - t
        peer = f"today's path, RK4 auto ({rk4:.1f} s; final states {_relative(theirs, ours):.1e} apart)"
    return Result("linear_10k", f"linear fleet, 10⁴ followers (pinned ring), 10 s, default integrator "
                  f"({ours.integration.plan.method})", peer, seconds, "s", "≤ 20 s", seconds <= 20)


def _relative(a, b) -> float:
    """Largest relative difference of the final positions and velocities of two trajectories."""
    return max(float(np.linalg.norm(getattr(a, k)[-1] - getattr(b, k)[-1]) / np.linalg.norm(getattr(b, k)[-1]))
               for k in ("p", "v"))


@target
def stiff_ring_100(args) -> Result:
    """Issue 15: a ring of 100 with one pin (λ₀ ≈ 9e-4, gains ≈ 1e4, |dt μ| ≈ 28). RK4 at the grid
    step diverged (a false exit 4); verify now propagates it exactly. Peer: scipy's stiff BDF with
    the exact sparse Jacobian on the same cascade; both checked against a dense expm."""
    import scipy.sparse as sp
    from scipy.integrate import solve_ivp
    from scipy.linalg import expm

    T = 5.0
    run, F, z0, ours = _linear_fleet(100, T, pin_every=100)
    reference = expm(F.toarray() * T) @ z0
    rhs = lambda t, z: (F @ z.reshape(-1, 5)).ravel()  # noqa: E731
    J = sp.kron(F, sp.identity(5), format="csc")  # the five channels interleaved as in z.ravel()
    ivp = lambda: solve_ivp(rhs, (0, T), z0.ravel(), method="BDF", jac=J, rtol=1e-6,  # noqa: E731
                            atol=1e-9 * np.abs(z0).max())
    t_ours, t_ivp = best_of(run, 2), best_of(ivp, 2)
    theirs = ivp().y[:, -1].reshape(-1, 5)
    err = lambda z: float(np.linalg.norm(z - reference) / np.linalg.norm(reference))  # noqa: E731
    ratio = t_ours / t_ivp
    return Result("stiff_ring_100", f"linear fleet, ring of 100 pinned once, 5 s, default integrator (exact: "
                  f"{t_ours:.2f} s, final state {err(ours):.1e} relative of expm; before: exit 4 at 0.08 s)",
                  f"solve_ivp BDF rtol 1e-6 with the sparse Jacobian ({t_ivp:.2f} s, {err(theirs):.1e})",
                  ratio, "×", "≤ 1 and ≤ 1e-6", ratio <= 1 and err(ours) <= 1e-6)


@target
def design_vs_are(args) -> Result:
    """From-scratch LMI design of the paper's set against the two Riccati equations it reduces to."""
    import scipy.linalg as sla

    from uuvsynth.lmi.channel import A_0s, A_s, B_0s, C_s

    top = uuvsynth.load_topology(ROOT / "configs" / "paper_switching.yaml")
    uuvsynth.design(top)  # warm-up: cvxpy compiles its problems once per process
    ours = statistics.median([best_of(lambda: uuvsynth.design(top), 1) for _ in range(5)])
    lam, s = 0.5, top.design

    def are():
        r = np.array([[1 / (2 * lam)]])
        sla.solve_continuous_are((A_s + s.alpha_o * np.eye(3)).T, C_s.T, s.gamma * np.eye(3), r)
        sla.solve_continuous_are(A_0s + s.alpha_c * np.eye(2), B_0s, s.gamma * np.eye(2), r)

    peer = statistics.median([best_of(are, 1) for _ in range(20)])
    return Result("design_vs_are",
                  f"design + certificate of configs/paper_switching.yaml in process ({ours * 1e3:.0f} ms)",
                  f"solve_continuous_are for both Riccati equations ({peer * 1e3:.2f} ms)", ours / peer, "×",
                  "≤ 100 ms absolute", ours <= 0.1)


# --------------------------------------------------------------------------------------------------
# Issue 9: sweeps on Dask
# --------------------------------------------------------------------------------------------------


@target
def sweep_dask(args) -> Result:
    """A 16-point sweep (each point ≈ 1–2 s: design + 2 Monte-Carlo runs) in this process, on a
    1-worker and on a 2-worker local Dask cluster; cluster start-up is counted. The runs fly 200 s:
    since exact propagation and its batched spans (issue 14) a 20 s run costs a tenth of a second,
    and the cluster's fixed start-up would be measured instead of the sweep."""
    import tempfile

    import yaml

    from uuvsynth.study.sweep import load_sweep, run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        doc = yaml.safe_load((ROOT / "configs" / "paper_fixed.yaml").read_text())
        doc["verify"] = {"model": "linear", "baseline": False, "duration": 200.0, "sensing": {"rate": 20}}
        (Path(tmp) / "top.yaml").write_text(yaml.safe_dump(doc))
        (Path(tmp) / "s.yaml").write_text("topology: top.yaml\nruns: 2\ngrid:\n"
                                           "  design.observer_decay: [0.5, 1, 2, 4]\n"
                                           "  verify.sensing.noise: [0.0, 0.01, 0.02, 0.05]\n")
        s = load_sweep(Path(tmp) / "s.yaml")
        timed = {}
        for label, workers in (("in-process", 1), ("dask-1", None), ("dask-2", 2)):
            out = Path(tmp) / label
            t = time.perf_counter()
            if label == "dask-1":  # a one-worker cluster: the overhead of Dask alone
                from uuvsynth.study.sweep import Executor, _client

                rows: dict = {}
                ex = Executor(workers=1)
                ex.client = _client(1, None)
                with ex:
                    ex.run([(s.document, s.topology, p, s.runs) for p in s.points], rows.__setitem__)
            else:
                run_sweep(s, out, workers=workers)
            timed[label] = time.perf_counter() - t
    overhead = timed["dask-1"] / timed["in-process"] - 1
    ratio = timed["dask-2"] / timed["in-process"]
    return Result("sweep_dask", f"16-point sweep on 2 workers ({timed['dask-2']:.1f} s); Dask overhead on one "
                  f"worker {100 * overhead:+.1f} % ({timed['dask-1']:.1f} s)", f"--workers 1, in process "
                  f"({timed['in-process']:.1f} s)", ratio, "×", "≤ 0.6×, overhead ≤ 5 %",
                  ratio <= 0.6 and overhead <= 0.05)


# --------------------------------------------------------------------------------------------------
# Runner
# --------------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------------
# Issue 13: the network certificate
# --------------------------------------------------------------------------------------------------


def _realistic():
    from uuvsynth.certificate.recertify import Deployed

    top = uuvsynth.load_topology(ROOT / "configs" / "paper_switching_remus100.yaml")
    d = uuvsynth.design(top)
    return top, d.analysis.graphs, Deployed(d.synthesis.gains, 0.0, 0.0)


@target
def network_certificate_4(args) -> Result:
    """ρ_net of both laws on the realistic network against the idealised certificate of the same file."""
    from uuvsynth.certificate.netcert import network_certificate
    from uuvsynth.certificate.recertify import certify_gains

    top, graphs, dep = _realistic()
    ideal = best_of(lambda: certify_gains(dep, [top]), repeat=5)
    net = best_of(lambda: network_certificate(top, graphs, dep.gains), repeat=5)
    return Result("network_certificate_4",
                  f"network certificate of the realistic 4-follower config ({net * 1e3:.0f} ms)",
                  f"its idealised certificate (certify_gains, {ideal * 1e3:.1f} ms)", net / ideal, "×",
                  "≤ 0.3 s absolute", net <= 0.3)


@target
def network_margins_4(args) -> Result:
    """The four margins (stable gains: every scan runs far) against the idealised certificate."""
    from uuvsynth.certificate.netcert import network_margins
    from uuvsynth.certificate.recertify import certify_gains
    from uuvsynth.lmi.channel import Gains

    top, graphs, dep = _realistic()
    lam = uuvsynth.analyze(top).lambda0
    K = np.array([-0.25, -1.0]) / lam  # poles −0.5 1/s; observer −0.2 1/s at λ0: certified on this network
    gains = Gains(np.array([0.6, 0.12, 0.008]) / lam, K, K)
    ideal = best_of(lambda: certify_gains(dep, [top]), repeat=5)
    seconds = best_of(lambda: network_margins(top, graphs, gains), repeat=1)
    return Result("network_margins_4", f"four network margins of the realistic config, stable gains ({seconds:.2f} s)",
                  f"its idealised certificate ({ideal * 1e3:.1f} ms)", seconds / ideal, "×", "≤ 5 s absolute",
                  seconds <= 5.0)


@target
def network_certificate_1000(args) -> Result:
    """A fixed 1,000-follower random geometric fleet on the realistic network: matrix-free Arnoldi.

    Two gain sets, each certified for both laws, (57) and (101): the target is timed on the issue's
    slow gains (observer poles at −0.2 1/s, controller poles at −0.5 1/s at λ₀; ρ_net 0.876 on the
    4-follower fleet); the file's paper-strict γ = 0.01 gains are reported beside them. Peak memory:
    tracemalloc's peak over a second certificate of the slow gains (NumPy reports its buffers to it).
    """
    import tracemalloc

    from scipy.spatial import cKDTree

    from uuvsynth.certificate.netcert import network_certificate
    from uuvsynth.lmi.channel import Gains

    pts = np.random.default_rng(5).uniform(0, 1, (1000, 2))
    pairs = cKDTree(pts).query_pairs(0.06, output_type="ndarray")
    doc = {"followers": 1000, "edges": [[int(i) + 1, int(j) + 1] for i, j in pairs], "leader": list(range(1, 1001, 10)),
           "verify": {"dt": 0.002, "sensing": {"rate": 10, "latency": 0.1}, "comms": {"rate": 5, "delay": 0.2}},
           "design": {"paper_strict": True, "gamma": 0.01}}
    top = parse_topology(doc, "rgg1000.yaml")
    d = uuvsynth.design(top)
    from uuvsynth.certificate.recertify import Deployed, certify_gains

    dep = Deployed(d.synthesis.gains, 0.0, 0.0)
    ideal = best_of(lambda: certify_gains(dep, [top]), repeat=1)
    lam0 = d.analysis.lambda0
    K = np.array([-0.25, -1.0]) / lam0  # (s + 0.5)² = s² − λ₀ (k₂ s + k₁)
    clear = Gains(np.array([0.6, 0.12, 0.008]) / lam0, K, K)  # (s + 0.2)³ = s³ + λ₀ (l₁ s² + l₂ s + l₃)

    def timed(gains):
        t = time.perf_counter()
        net = network_certificate(top, d.analysis.graphs, gains)
        return time.perf_counter() - t, net

    def radii(net) -> str:
        return ", ".join(f"{law} " + (f"ρ_net {r.rho:.5f} ({r.method})" if r.rho is not None else r.method)
                         for law, r in (("(57)", net.deso), ("(101)", net.baseline)))

    seconds, stable = timed(clear)
    marginal_s, marginal = timed(d.synthesis.gains)
    tracemalloc.start()
    timed(clear)
    gb = tracemalloc.get_traced_memory()[1] / 2**30
    tracemalloc.stop()
    decided = stable.deso.rho is not None and stable.baseline.rho is not None
    return Result("network_certificate_1000", f"network certificate, 1,000-follower RGG, both laws, slow gains "
                  f"({seconds:.1f} s, peak {gb:.2f} GB: {radii(stable)}); paper-strict gains ({marginal_s:.1f} s: "
                  f"{radii(marginal)})", f"its idealised certificate ({ideal:.2f} s)", seconds / ideal, "×",
                  "≤ 30 s, ≤ 2 GB, decided (slow gains)", decided and seconds <= 30 and gb <= 2)


# --------------------------------------------------------------------------------------------------
# Issue 14: exact propagation of the linear model
# --------------------------------------------------------------------------------------------------


def _realistic_linear(seconds: float):
    """The realistic network (sampled noisy sensing, late lossy packets) on the linear model with
    gains its network certificate accepts (poles −0.5 1/s, observer −0.2 1/s at λ0) and no actuator
    limits (with the REMUS 100 preset the linear input is clipped most of the time: RK4 throughout)."""
    from uuvsynth.lmi.channel import Gains

    top, graphs, _ = _realistic()
    lam = uuvsynth.analyze(top).lambda0
    K = np.array([-0.25, -1.0]) / lam
    gains = Gains(np.array([0.6, 0.12, 0.008]) / lam, K, K)
    s = replace(top.verify, model="linear", duration=seconds, actuators=ActuatorSettings())
    return top, graphs, gains, s


def _todays_path(fn):
    """``fn()`` on the path before exact propagation (RK4 auto on every linear row)."""
    from uuvsynth.sim import simulation

    keep = simulation._prefer_exact
    simulation._prefer_exact = lambda *a: False
    try:
        return fn()
    finally:
        simulation._prefer_exact = keep


@target
def exact_realistic_4(args) -> Result:
    seconds = 20.0 if args.quick else 120.0
    top, graphs, gains, s = _realistic_linear(seconds)
    runs = (Run("linear", "deso"), Run("linear", "baseline"))
    def sim(st):
        return simulate_runs(top, graphs, gains, runs, settings=st, record=True)
    ours, today = best_of(lambda: sim(s), 2), best_of(lambda: _todays_path(lambda: sim(s)), 2)
    fine = sim(replace(s, integrator="rk4", dt=s.dt / 10))
    def err(trs):
        return max(float(np.abs(a.p - f.p).max()) for a, f in zip(trs, fine))
    e_ours, e_today = err(sim(s)), err(_todays_path(lambda: sim(s)))
    ratio = today / ours
    return Result("exact_realistic_4", f"realistic 4-follower network, linear model, DESO + (101), {seconds:g} s, "
                  f"exact between events ({ours:.2f} s, max |p − p_RK4(dt/10)| {e_ours:.1e} m)",
                  f"today's path, RK4 auto ({today:.2f} s, {e_today:.1e} m)", ratio, "×",
                  "≥ 10× and at least as close", ratio >= 10 and e_ours <= e_today)


@target
def mc_linear_100(args) -> Result:
    from uuvsynth.study.montecarlo import monte_carlo

    top, graphs, gains, s = _realistic_linear(120.0)
    t = time.perf_counter()
    mc = monte_carlo(top, gains, s, runs=100, graphs=graphs)
    seconds = time.perf_counter() - t
    peer = best_of(lambda: _todays_path(lambda: uuvsynth.verify(top, gains, s, graphs=graphs)), 1)
    return Result("mc_linear_100", f"`verify --runs 100 --model linear` on the realistic 4-follower case, seeds "
                  f"batched ({seconds:.1f} s, pass rate {mc.pass_rate:.2f})", f"one run on today's path "
                  f"({peer:.2f} s, × 100 ≈ {100 * peer:.0f} s)", seconds, "s", "≤ 20 s", seconds <= 20)


HEADER = "| target | measured | peer | value | target | met |\n|---|---|---|---|---|---|"


def row(r: Result) -> str:
    """One Markdown table row of a result (the same for a live run and a rendered results file)."""
    note = f" ({r.note})" if r.note else ""
    value = "—" if r.value is None else f"{r.value:.3g} {r.unit}"
    return f"| {r.name} | {r.measured}{note} | {r.peer} | {value} | {r.target} | {'yes' if r.met else 'NO'} |"


def markdown(document: dict) -> str:
    """The performance page: provenance, then one row per result of a results file."""
    lines = ["# Performance", "",
             "<!-- generated by `python benchmarks/run.py --markdown FILE`: do not edit by hand -->", "",
             f"Measured {document['date']} on {document['machine']}: `{document['command']}`.", ""]
    if document.get("source"):
        lines += [document["source"], ""]
    lines += [HEADER] + [row(Result(**r)) for r in document["results"]]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=sorted(TARGETS), help="run these targets only")
    ap.add_argument("--quick", action="store_true", help="smaller peers where a target allows it")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--markdown", type=Path, metavar="RESULTS",
                    help="print the performance page of a --json results file and exit (runs nothing)")
    args = ap.parse_args()
    if args.markdown:
        sys.stdout.write(markdown(json.loads(args.markdown.read_text())))
        return
    results = []
    print(HEADER)
    for name in args.only or TARGETS:
        r = TARGETS[name](args)
        results.append(r)
        print(row(r), flush=True)
    if args.json:
        document = {"date": datetime.datetime.now(datetime.UTC).date().isoformat(),
                    "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
                    "command": " ".join(["python benchmarks/run.py", *sys.argv[1:]]),
                    "results": [asdict(r) for r in results]}
        args.json.write_text(json.dumps(document, indent=2, ensure_ascii=False) + "\n")


if __name__ == "__main__":
    main()
