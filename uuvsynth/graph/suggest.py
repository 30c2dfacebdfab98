"""graph — links and pins that raise λ₀ most, per mode (``uuvsynth analyze --suggest K``).

λ₀ (79) is the smallest positive eigenvalue of the structure matrix, and every gain grows as it
shrinks. For a simple eigenvalue λ with unit eigenvector u, adding a link ``i–j`` of weight w
changes H by ``w (e_i − e_j)(e_i − e_j)ᵀ`` and a pin at i by ``w e_i e_iᵀ``, so to first order

    Δλ ≈ w (u_i − u_j)²       (link)          Δλ ≈ w u_i²       (pin)

The suggestion is greedy: rank every candidate by that estimate, take the best, confirm it by
recomputing the spectrum (a candidate that does not raise λ₀ — a repeated eigenvalue, or a pin that
wakes up a component the leader did not reach — is skipped), and repeat with the new graph.
Candidates are every missing link and every unpinned follower; above ``FULL_CANDIDATES`` followers,
only the links between the ``EXTREMES`` largest and smallest entries of u (where ``(u_i − u_j)²``
is largest) and the ``EXTREMES`` largest pins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..io.config import Topology
from .topology import Graph, build_graph, topology_graphs

FULL_CANDIDATES = 2000  # followers: up to this many, every missing link is a candidate
EXTREMES = 32
WEIGHT = 1.0  # weight of a suggested link or pin
SUGGEST_FLEET_LIMIT = 5000  # followers: the eigenvectors are dense (eigh of the whole H per candidate tried)


@dataclass(frozen=True)
class Suggestion:
    """One addition to one mode, with the first-order estimate beside the recomputed value.

    Attributes
    ----------
    mode : str
    kind : {"link", "pin"}
    nodes : tuple of str
    before, after : float
        λ_min of the mode before and after this addition (recomputed).
    estimate : float
        First-order estimate of ``after − before``.
    """

    mode: str
    kind: str
    nodes: tuple[str, ...]
    before: float
    after: float
    estimate: float

    @property
    def label(self) -> str:
        return f"link {self.nodes[0]}–{self.nodes[1]}" if self.kind == "link" else f"pin {self.nodes[0]}"


def _lambda_min(graph: Graph) -> tuple[float, np.ndarray]:
    """Smallest positive eigenvalue and its unit eigenvector over the whole mode."""
    lam, U = np.linalg.eigh(graph.dense_H())
    zeros = sum(not c.pinned for c in graph.components)  # the structural zeros come first
    return float(lam[zeros]), U[:, zeros]


def _candidates(graph: Graph, u: np.ndarray):
    n = graph.n
    present = set(zip(graph.i.tolist(), graph.j.tolist()))
    if n <= FULL_CANDIDATES:
        i, j = np.triu_indices(n, k=1)
        nodes = None
    else:
        order = np.argsort(u)
        nodes = np.r_[order[:EXTREMES], order[-EXTREMES:]]
        i, j = np.meshgrid(nodes, nodes, indexing="ij")
        keep = i < j
        i, j = i[keep], j[keep]
    fresh = np.array([(a, b) not in present for a, b in zip(i.tolist(), j.tolist())], dtype=bool)
    links = [("link", (int(a), int(b)), WEIGHT * (u[a] - u[b]) ** 2) for a, b in zip(i[fresh], j[fresh])]
    unpinned = np.flatnonzero(graph.b == 0)
    if nodes is not None:
        unpinned = unpinned[np.argsort(-u[unpinned] ** 2)[:EXTREMES]]
    pins = [("pin", (int(a),), WEIGHT * u[a] ** 2) for a in unpinned]
    return sorted(links + pins, key=lambda c: -c[2])


def _with(graph: Graph, kind: str, nodes: tuple[int, ...]) -> Graph:
    if kind == "link":
        a, b = nodes
        return build_graph(graph.name, graph.n, np.r_[graph.i, a], np.r_[graph.j, b], np.r_[graph.w, WEIGHT], graph.b)
    b = graph.b.copy()
    b[nodes[0]] = WEIGHT
    return build_graph(graph.name, graph.n, graph.i, graph.j, graph.w, b)


def suggest(topology: Topology, count: int) -> tuple[Suggestion, ...]:
    """Up to ``count`` additions per mode that most raise the mode's λ_min, greedily (see module).

    Returns
    -------
    tuple of Suggestion
        Mode by mode, in the order picked.
    """
    if topology.n_followers > SUGGEST_FLEET_LIMIT:
        raise ConfigError(f"{topology.source}: followers: the suggestions handle fleets of up to "
                          f"{SUGGEST_FLEET_LIMIT:,} followers (dense eigenvectors), this one has "
                          f"{topology.n_followers:,}")
    names = topology.followers
    out = []
    for graph in topology_graphs(topology):
        for _ in range(count):
            before, u = _lambda_min(graph)
            for kind, nodes, estimate in _candidates(graph, u):
                trial = _with(graph, kind, nodes)
                after, _ = _lambda_min(trial)
                if after > before * (1 + 1e-9):
                    out.append(Suggestion(graph.name, kind, tuple(names[k] for k in nodes), before, after, estimate))
                    graph = trial
                    break
            else:
                break  # nothing raises λ_min any more
    return tuple(out)
