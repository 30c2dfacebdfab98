"""graph — graph matrices of each mode: Laplacian L, pinning B, structure matrix H = L + B (SPEC A1).

A graph keeps its edge list; its matrices, components and zero count are the graph kernel's
(:mod:`uuvsynth.graph.kernel`) for a batch of one: dense NumPy arrays up to ``DENSE_LIMIT`` followers and
``scipy.sparse`` CSR above, so that large fleets cost memory in proportion to their edges and small
ones never import scipy.sparse. Connected components come from the graph itself, not from
eigenvalues, so whether a component is reachable from the leader is decided exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..io.config import Mode, Topology
from . import kernel
from .kernel import DENSE_LIMIT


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
        return kernel.degrees(self.n, 1, self._k, self.i, self.j, self.w)[0]

    @cached_property
    def _k(self) -> np.ndarray:
        return np.zeros(self.i.size, dtype=np.int64)  # every edge in graph 0 of a batch of one

    def _matrix(self, diagonal: np.ndarray, off: float):
        """``diag(diagonal) + off · A_G`` as a dense array or CSR matrix."""
        M = kernel.matrices(self.n, self._k, self.i, self.j, self.w, diagonal[None], off)
        return M[0] if self.dense else M

    @cached_property
    def adjacency(self):
        """Symmetric weights ``A_G``, shape (N, N), zero diagonal."""
        return self._matrix(np.zeros(self.n), 1.0)

    @cached_property
    def H(self):
        """Structure matrix ``H = L + B``, shape (N, N), symmetric positive semidefinite."""
        return self._matrix(self.degree + self.b, -1.0)

    def dense_H(self) -> np.ndarray:
        """``H`` as a NumPy array whatever the size (for tests and small analyses)."""
        return self.H if self.dense else self.H.toarray()

    @cached_property
    def _labels(self) -> np.ndarray:
        return kernel.component_labels(self.n, 1, self._k, self.i, self.j)

    @cached_property
    def components(self) -> tuple[Component, ...]:
        """Connected components of the follower graph, in order of their smallest node."""
        labels = self._labels[0]
        pinned = kernel.reached(self._labels, self.b[None])[0]
        order = np.argsort(labels, kind="stable")
        splits = np.flatnonzero(np.diff(labels[order])) + 1
        groups = np.split(order, splits)  # each group ascending because argsort is stable
        return tuple(Component(nodes=g, pinned=bool(pinned[g[0]])) for g in groups)

    @property
    def unreachable(self) -> np.ndarray:
        """Followers in components with no pinned node (not reached by the leader in this mode)."""
        return np.flatnonzero(~kernel.reached(self._labels, self.b[None])[0])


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
    """Graph matrices of one :class:`~uuvsynth.io.config.Mode` over ``n`` followers."""
    return build_graph(mode.name, n, *kernel.graph_arrays(mode, n))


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
