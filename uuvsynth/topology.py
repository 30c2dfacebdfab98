"""Stage 2 — graph matrices of each mode: Laplacian L, pinning B, structure matrix H = L + B (SPEC A1).

Matrices are ``scipy.sparse`` CSR so that large fleets cost memory in proportion to their edges.
Connected components come from the graph itself (``scipy.sparse.csgraph``), not from eigenvalues, so
whether a component is reachable from the leader is decided exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .config import Mode, Topology


@dataclass(frozen=True)
class Component:
    """A connected component ("subpart graph", paper Example 1) of one mode's follower graph.

    Attributes
    ----------
    nodes : tuple of int
        0-based follower indices, ascending.
    pinned : bool
        True if some node of the component receives the leader's state (``b_i > 0``).
    """

    nodes: tuple[int, ...]
    pinned: bool


@dataclass(frozen=True)
class Graph:
    """Graph matrices of one mode.

    Attributes
    ----------
    name : str
        Mode name.
    adjacency : scipy.sparse.csr_matrix, shape (N, N)
        Symmetric weights ``a_ij``, zero diagonal.
    b : ndarray, shape (N,)
        Pinning weights ``b_i`` (the diagonal of B).
    components : tuple of Component
        Connected components of the follower graph, in order of their smallest node.
    """

    name: str
    adjacency: sp.csr_matrix
    b: np.ndarray
    components: tuple[Component, ...]

    @property
    def n(self) -> int:
        return self.b.shape[0]

    @property
    def laplacian(self) -> sp.csr_matrix:
        """L = D − A_G, shape (N, N)."""
        degree = np.asarray(self.adjacency.sum(axis=1)).ravel()
        return (sp.diags(degree) - self.adjacency).tocsr()

    @property
    def H(self) -> sp.csr_matrix:
        """Structure matrix H = L + B, shape (N, N), symmetric positive semidefinite."""
        return (self.laplacian + sp.diags(self.b)).tocsr()

    @property
    def unreachable(self) -> tuple[int, ...]:
        """Followers in components with no pinned node (not reached by the leader in this mode)."""
        return tuple(i for c in self.components if not c.pinned for i in c.nodes)


def _components(adjacency: sp.csr_matrix, b: np.ndarray) -> tuple[Component, ...]:
    count, labels = connected_components(adjacency, directed=False)
    order = np.argsort(labels, kind="stable")
    splits = np.flatnonzero(np.diff(labels[order])) + 1
    groups = np.split(order, splits)  # each group ascending because argsort is stable
    comps = [Component(nodes=tuple(int(i) for i in g), pinned=bool(np.any(b[g] > 0))) for g in groups]
    return tuple(sorted(comps, key=lambda c: c.nodes[0]))


def build_graph(name: str, adjacency: sp.spmatrix, b: np.ndarray) -> Graph:
    """Graph from a symmetric adjacency matrix and pinning weights."""
    adjacency = sp.csr_matrix(adjacency, dtype=float)
    b = np.asarray(b, dtype=float)
    return Graph(name=name, adjacency=adjacency, b=b, components=_components(adjacency, b))


def mode_graph(mode: Mode, n: int) -> Graph:
    """Graph matrices of one :class:`~uuvsynth.config.Mode` over ``n`` followers."""
    if mode.edges:
        i, j, w = (np.array(c) for c in zip(*mode.edges))
        rows, cols, vals = np.r_[i, j].astype(int), np.r_[j, i].astype(int), np.r_[w, w]
    else:
        rows = cols = np.zeros(0, dtype=int)
        vals = np.zeros(0)
    adjacency = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    b = np.zeros(n)
    for i, w in mode.pins:
        b[i] = w
    return build_graph(mode.name, adjacency, b)


def topology_graphs(topology: Topology) -> tuple[Graph, ...]:
    """One :class:`Graph` per mode of the topology, in file order."""
    return tuple(mode_graph(m, topology.n_followers) for m in topology.modes)


def union_graph(graphs: tuple[Graph, ...] | list[Graph], name: str = "union") -> Graph:
    """Union of several modes (Definition 3): its H is the sum of theirs (Assumption 3)."""
    adjacency = sum((g.adjacency for g in graphs), sp.csr_matrix(graphs[0].adjacency.shape))
    return build_graph(name, adjacency, sum(g.b for g in graphs))
