"""Stage 2 — graph matrices of each mode: Laplacian L, pinning B, structure matrix H = L + B (SPEC A1).

A graph keeps its edge list; its matrices are dense NumPy arrays up to ``DENSE_LIMIT`` followers and
``scipy.sparse`` CSR above, so that large fleets cost memory in proportion to their edges and small
ones never import scipy.sparse (re-certifying a deployed design from the command line stays at the
cost of importing NumPy). Connected components come from the graph itself — label propagation for
small graphs (batched over many graphs at once), ``scipy.sparse.csgraph`` for large ones — not from
eigenvalues, so whether a component is reachable from the leader is decided exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .config import Mode, Topology

DENSE_LIMIT = 256  # followers: up to this many, matrices are dense (faster, and no scipy.sparse import)


@dataclass(frozen=True)
class Component:
    """A connected component ("subpart graph", paper Example 1) of one mode's follower graph.

    Attributes
    ----------
    nodes : ndarray of int
        0-based follower indices, ascending.
    pinned : bool
        True if some node of the component receives the leader's state (``b_i > 0``).
    """

    nodes: np.ndarray
    pinned: bool

    @property
    def size(self) -> int:
        return int(self.nodes.size)


@dataclass(frozen=True, eq=False)
class Graph:
    """Graph matrices of one mode.

    Attributes
    ----------
    name : str
        Mode name.
    n : int
        Number of followers.
    i, j : ndarray of int, shape (E,)
        Edge endpoints, ``i < j``.
    w : ndarray, shape (E,)
        Edge weights ``a_ij > 0``.
    b : ndarray, shape (N,)
        Pinning weights ``b_i`` (the diagonal of B).
    """

    name: str
    n: int
    i: np.ndarray
    j: np.ndarray
    w: np.ndarray
    b: np.ndarray

    @property
    def dense(self) -> bool:
        """Whether the matrices are NumPy arrays (small fleets) rather than sparse CSR."""
        return self.n <= DENSE_LIMIT

    @cached_property
    def degree(self) -> np.ndarray:
        """Weighted degree ``Σ_j a_ij``, shape (N,)."""
        return np.bincount(self.i, self.w, self.n) + np.bincount(self.j, self.w, self.n)

    def _matrix(self, diagonal: np.ndarray, off: float):
        """``diag(diagonal) + off · A_G`` as a dense array or CSR matrix."""
        if self.dense:
            M = np.diag(diagonal)
            np.add.at(M, (self.i, self.j), off * self.w)  # add.at: an edge listed in two modes adds up
            np.add.at(M, (self.j, self.i), off * self.w)
            return M
        import scipy.sparse as sp

        k = np.arange(self.n)
        rows = np.r_[k, self.i, self.j]
        cols = np.r_[k, self.j, self.i]
        vals = np.r_[diagonal, off * self.w, off * self.w]
        return sp.csr_matrix((vals, (rows, cols)), shape=(self.n, self.n))

    @cached_property
    def adjacency(self):
        """Symmetric weights ``A_G``, shape (N, N), zero diagonal."""
        return self._matrix(np.zeros(self.n), 1.0)

    @cached_property
    def laplacian(self):
        """``L = D − A_G``, shape (N, N)."""
        return self._matrix(self.degree, -1.0)

    @cached_property
    def H(self):
        """Structure matrix ``H = L + B``, shape (N, N), symmetric positive semidefinite."""
        return self._matrix(self.degree + self.b, -1.0)

    def dense_H(self) -> np.ndarray:
        """``H`` as a NumPy array whatever the size (for tests and small analyses)."""
        return self.H if self.dense else self.H.toarray()

    @cached_property
    def components(self) -> tuple[Component, ...]:
        """Connected components of the follower graph, in order of their smallest node."""
        labels = component_labels(self.n, self.i, self.j)
        order = np.argsort(labels, kind="stable")
        splits = np.flatnonzero(np.diff(labels[order])) + 1
        groups = np.split(order, splits)  # each group ascending because argsort is stable
        comps = [Component(nodes=g, pinned=bool(np.any(self.b[g] > 0))) for g in groups]
        return tuple(sorted(comps, key=lambda c: int(c.nodes[0])))

    @property
    def unreachable(self) -> np.ndarray:
        """Followers in components with no pinned node (not reached by the leader in this mode)."""
        parts = [c.nodes for c in self.components if not c.pinned]
        return np.sort(np.concatenate(parts)) if parts else np.zeros(0, dtype=int)


def component_labels(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Connected-component label of each of ``n`` nodes for the undirected edges ``(i, j)``: the
    smallest node of its component."""
    if n > DENSE_LIMIT:
        import scipy.sparse as sp
        from scipy.sparse.csgraph import connected_components

        adjacency = sp.csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
        count, labels = connected_components(adjacency, directed=False)
        smallest = np.full(count, n)
        np.minimum.at(smallest, labels, np.arange(n))
        return smallest[labels]
    linked = np.zeros((1, n, n), dtype=bool)
    linked[0, i, j] = linked[0, j, i] = True
    return dense_component_labels(linked)[0]


def dense_component_labels(linked: np.ndarray) -> np.ndarray:
    """Component labels (the smallest node of each component) of a stack of graphs.

    Parameters
    ----------
    linked : ndarray of bool, shape (B, n, n)
        Symmetric adjacency patterns.

    Returns
    -------
    ndarray of int, shape (B, n)

    Each node takes the smallest label among itself and its neighbours until nothing changes:
    as many sweeps as the largest component's diameter, each one array operation over the stack.
    """
    B, n = linked.shape[:2]
    labels = np.broadcast_to(np.arange(n), (B, n)).copy()
    while True:
        seen = np.where(linked, labels[:, None, :], n).min(axis=2)
        new = np.minimum(labels, seen)
        if np.array_equal(new, labels):
            return labels
        labels = new


def blocks(graph: Graph, nodes: np.ndarray) -> np.ndarray:
    """Principal blocks of ``H`` on disjoint node sets of one size, shape (B, s, s), from the edge list.

    ``nodes`` (B, s) holds node sets that no edge of the graph leaves (components of this graph or
    of a union it belongs to), so every edge with one end in a set has both there.
    """
    count, s = nodes.shape
    block = np.full(graph.n, -1)
    pos = np.zeros(graph.n, dtype=np.int64)
    block[nodes.ravel()] = np.repeat(np.arange(count), s)
    pos[nodes.ravel()] = np.tile(np.arange(s), count)
    out = np.zeros((count, s, s))
    inside = block[graph.i] >= 0
    k, a, b, w = block[graph.i[inside]], pos[graph.i[inside]], pos[graph.j[inside]], graph.w[inside]
    np.add.at(out, (k, a, b), -w)  # add.at: an edge listed in two modes (a union) adds up
    np.add.at(out, (k, b, a), -w)
    out[:, np.arange(s), np.arange(s)] = (graph.degree + graph.b)[nodes]
    return out


def build_graph(name: str, n: int, i, j, w, b) -> Graph:
    """Graph from edge arrays (``i < j``) and pinning weights."""
    return Graph(name, n, np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64),
                 np.asarray(w, dtype=float), np.asarray(b, dtype=float))


def mode_graph(mode: Mode, n: int) -> Graph:
    """Graph matrices of one :class:`~uuvsynth.config.Mode` over ``n`` followers."""
    i, j, w = (np.array(c) for c in zip(*mode.edges)) if mode.edges else (np.zeros(0, int),) * 2 + (np.zeros(0),)
    b = np.zeros(n)
    for k, weight in mode.pins:
        b[k] = weight
    return build_graph(mode.name, n, i, j, w, b)


def topology_graphs(topology: Topology) -> tuple[Graph, ...]:
    """One :class:`Graph` per mode of the topology, in file order."""
    return tuple(mode_graph(m, topology.n_followers) for m in topology.modes)


def union_graph(graphs: tuple[Graph, ...] | list[Graph], name: str = "union") -> Graph:
    """Union of several modes (Definition 3): its H is the sum of theirs (Assumption 3)."""
    return build_graph(name, graphs[0].n, np.concatenate([g.i for g in graphs]), np.concatenate([g.j for g in graphs]),
                       np.concatenate([g.w for g in graphs]), sum(g.b for g in graphs))


def brief(names, limit: int = 6) -> str:
    """Follower names for a message: all of a few, the first ``limit`` of many with the count."""
    names = list(names)
    shown = ", ".join(names[:limit])
    return shown + (f" … ({len(names):,} followers)" if len(names) > limit else "")


def assumption_message(top: Topology, unreachable) -> str:
    """The one-line reason of a failed Assumption 2 or 3: file, YAML path, followers, what to do."""
    who = brief(unreachable, 20)
    if top.generator is not None and "graph" in top.generator:
        denser = " or raise generate.range" if top.generator["graph"] == "random-geometric" else ""
        drop = " or lower generate.modes.dropout" if top.schedule is not None else ""
        return (f"{top.source}: generate.pins: followers {who} are not reachable from the leader "
                f"({'Assumption 2' if top.schedule is None else 'Assumption 3, over one cycle'}); "
                f"pin more followers{denser}{drop}")
    if top.schedule is None:
        mode = top.modes[0].name
        path = "leader" if mode == "fixed" else f"modes.{mode}.leader"
        return (f"{top.source}: {path}: followers {who} are not reachable from the leader "
                "(Assumption 2: H must be positive definite); pin one of them or add an edge to a pinned follower")
    return (f"{top.source}: schedule.sequence: over one cycle the leader never reaches followers {who} "
            "(Assumption 3: the union graph must connect every follower to the leader); add a mode that does")
