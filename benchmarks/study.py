"""Studies: what-if over every single failure (with the deployed gains, and redesigned against
``design`` per failure) and a parameter sweep on a local Dask cluster against the same sweep in process."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from common import ROOT, Result, best_of, ring, target

import uuvsynth
from uuvsynth.io.config import parse_topology


@target
def whatif_200(args) -> Result:
    """Every single failure of a 200-follower random geometric graph with the deployed gains, absolute."""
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


@target
def sweep_dask(args) -> Result:
    """A 16-point sweep (each point ≈ 1–2 s: design + 2 Monte-Carlo runs) in this process, on a
    1-worker and on a 2-worker local Dask cluster; cluster start-up is counted. The runs fly 200 s:
    with exact propagation a 20 s run costs about a tenth of a second, and the cluster's fixed
    start-up would be measured instead of the sweep."""
    import yaml

    from uuvsynth.study.sweep import Executor, _client, load_sweep, run_sweep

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
