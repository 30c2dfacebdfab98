"""Shared constants and helpers of the test modules (``from helpers import …``; fixtures are in conftest.py).

The test directories are not packages: pytest puts ``tests/`` on ``sys.path`` when it loads
conftest.py, which makes this module importable from every ``tests/<subpackage>/`` file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.linalg as sla
import yaml

from uuvsynth.graph.topology import mode_graph
from uuvsynth.io.config import parse_topology

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
EXAMPLES = ROOT / "examples"
BAD = ROOT / "tests" / "bad_configs"
DATA = ROOT / "tests" / "data"

# A quick scenario: the paper's fixed fleet on the double integrator for 3 s.
QUICK = {"model": "linear", "baseline": False, "duration": 3.0, "record_dt": 0.05}

# A74: jointly connected (leader → 1 in A, 1–2 in B), no mode connected on its own.
TWO_MODE_COUNTEREXAMPLE = {
    "name": "a74-counterexample",
    "followers": [1, 2],
    "modes": {"A": {"leader": [1]}, "B": {"edges": [[1, 2]]}},
    "schedule": {"sequence": ["A", "B"], "dwell": 0.5, "order": "cyclic"},
}


# A random-geometric generator: a 100 × 100 × 60 m box, range 22 m, every 25th follower pinned, all reached.
RGG = {"graph": "random-geometric", "range": 22.0, "box": [100, 100, 60], "seed": 3,
       "pins": {"every": 25, "reach_all": True}}


def quick(path=CONFIGS / "paper_fixed.yaml", **verify) -> dict:
    """The topology document at ``path`` with the QUICK scenario and ``verify`` over its ``verify``."""
    doc = yaml.safe_load(Path(path).read_text())
    doc["verify"] = {**doc.get("verify", {}), **QUICK, **verify}
    return doc


def generated(n: int, **generate):
    """A generated topology of n followers (the ``generate`` section of a topology file)."""
    return parse_topology({"followers": n, "generate": generate}, "gen.yaml")


def line(n: int):
    """A line of n followers, the leader pinning the first."""
    return parse_topology({"followers": n, "edges": [[i, i + 1] for i in range(1, n)], "leader": [1]}, "line.yaml")


def ring(n: int, pins):
    """A ring of n followers, the leader pinning ``pins``."""
    return parse_topology({"followers": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)], "leader": list(pins)},
                          "ring.yaml")


def smallest_positive(top) -> float:
    """λ0 of the first mode of ``top``, independently: dense eigvalsh, zeros counted from the components."""
    g = mode_graph(top.modes[0], top.n_followers)
    lam = np.linalg.eigvalsh(g.dense_H())
    return float(lam[sum(not c.pinned for c in g.components)])


def with_dwell(doc: dict, dwell) -> dict:
    return {**doc, "schedule": {**doc["schedule"], "dwell": dwell}}


def eig_conditioning(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Eigenvalues of M (n, n) with what their rounding error depends on.

    LAPACK balances M (a diagonal similarity B, same eigenvalues) and its QR algorithm returns the
    eigenvalues of ``B + E`` with ``‖E‖ ≤ η = n²·eps·‖B‖_F``; a simple or semisimple eigenvalue moves
    by at most its condition number κ = 1/|yᴴx| (unit left and right vectors) times η, to first order.

    Returns
    -------
    w : ndarray, shape (n,), complex
    kappa : ndarray, shape (n,)
        ∞ at a defective eigenvalue.
    eta : float
        The backward error bound η.
    norm : float
        ‖B‖_F.
    """
    n = len(M)
    with np.errstate(invalid="ignore"):  # scipy casts the scale's exponents; harmless for finite M
        B = sla.matrix_balance(M, permute=False)[0]
    norm = float(np.linalg.norm(B))
    w, vl, vr = sla.eig(B, left=True, right=True)
    with np.errstate(divide="ignore"):
        kappa = 1 / np.abs(np.einsum("ij,ij->j", vl.conj(), vr))
    return w, kappa, n * n * np.finfo(float).eps * norm, norm


def run_once(topology, gains, settings, seed: int):
    """Realisation ``seed`` alone, as plain numbers: a one-run Monte-Carlo never takes the batched path."""
    from dataclasses import replace

    from uuvsynth.study.montecarlo import monte_carlo

    return monte_carlo(topology, gains, replace(settings, seed=seed), runs=1).outcomes[0]
