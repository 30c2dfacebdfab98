"""Stage 3 — spectra of the structure matrices, λ_min and λ̄ (79), Assumptions 2 and 3 (SPEC A1).

Each mode's spectrum is assembled from its connected components (the paper's "subpart graphs"):
a component with a pinned node has ``H^p ≻ 0``; one without has ``H^p = L^p`` with exactly one zero
eigenvalue (eigenvector 1 on the component). That zero is known from the graph, so it is reported
as an exact ``0.0`` rather than as whatever rounding leaves of it; every other eigenvalue is positive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Topology
from .errors import TopologyError
from .topology import Graph, assumption_message, topology_graphs, union_graph


@dataclass(frozen=True)
class ComponentSpectrum:
    """Eigenvalues of one component's block ``H^p`` with its node set.

    Attributes
    ----------
    nodes : ndarray of int
        0-based follower indices, ascending.
    names : tuple of str
        Follower names of ``nodes``.
    pinned : bool
        Whether the leader reaches the component in this mode.
    eigenvalues : ndarray, shape (len(nodes),)
        Ascending; the first is exactly 0.0 when ``pinned`` is False.
    """

    nodes: np.ndarray
    names: tuple[str, ...]
    pinned: bool
    eigenvalues: np.ndarray

    @property
    def positive(self) -> np.ndarray:
        """The eigenvalues λ > 0 (all but the structural zero of an unpinned component)."""
        return self.eigenvalues if self.pinned else self.eigenvalues[1:]


@dataclass(frozen=True)
class ModeSpectrum:
    """Spectrum of one mode's H.

    Attributes
    ----------
    name : str
    eigenvalues : ndarray, shape (N,)
        spec(H), ascending, with exact zeros for unpinned components.
    positive : ndarray
        The eigenvalues λ > 0, ascending: the ones the gains must stabilise (SPEC A7.2).
    components : tuple of ComponentSpectrum
    lambda_min : float or None
        Smallest positive eigenvalue (79); None when the mode has none (no edge reaches the leader and
        no follower has a neighbour).
    """

    name: str
    eigenvalues: np.ndarray
    positive: np.ndarray
    components: tuple[ComponentSpectrum, ...]
    lambda_min: float | None

    @property
    def zero_count(self) -> int:
        return self.eigenvalues.size - self.positive.size


@dataclass(frozen=True)
class AssumptionCheck:
    """Assumption 2 (fixed) or Assumption 3 (switching, union over one cycle).

    Attributes
    ----------
    name : str
        ``"Assumption 2"`` or ``"Assumption 3"``.
    holds : bool
    lambda_min : float
        Smallest eigenvalue of H (fixed) or of Σ_σ H_σ over the modes of one cycle (switching);
        positive exactly when the assumption holds.
    unreachable : tuple of str
        Followers the leader does not reach.
    """

    name: str
    holds: bool
    lambda_min: float
    unreachable: tuple[str, ...]


@dataclass(frozen=True)
class Analysis:
    """Everything the graph stages know about a topology.

    Attributes
    ----------
    topology : Topology
    graphs : tuple of Graph
        One per mode, in file order.
    modes : tuple of ModeSpectrum
        One per mode, in file order.
    lambda0 : float
        λ_min(H) (fixed, (62)–(63)) or λ̄ = min_σ λ_min(H_σ) (switching, (79)–(81)).
    lambda0_mode : str
        The mode λ0 comes from.
    assumption : AssumptionCheck
    """

    topology: Topology
    graphs: tuple[Graph, ...]
    modes: tuple[ModeSpectrum, ...]
    lambda0: float
    lambda0_mode: str
    assumption: AssumptionCheck


def mode_spectrum(graph: Graph, names: tuple[str, ...]) -> ModeSpectrum:
    """Spectrum of one mode, assembled component by component (paper Example 1)."""
    H = graph.H
    comps = []
    for c in graph.components:
        idx = c.nodes
        lam = np.linalg.eigvalsh(H[np.ix_(idx, idx)] if graph.dense else H[idx][:, idx].toarray())
        if not c.pinned:
            lam[0] = 0.0  # the structural zero of L^p, eigenvector 1 on the component
        comps.append(ComponentSpectrum(c.nodes, tuple(names[i] for i in c.nodes), c.pinned, lam))
    eigenvalues = np.sort(np.concatenate([c.eigenvalues for c in comps]))
    positive = np.sort(np.concatenate([c.positive for c in comps]))
    return ModeSpectrum(
        name=graph.name,
        eigenvalues=eigenvalues,
        positive=positive,
        components=tuple(comps),
        lambda_min=float(positive[0]) if positive.size else None,
    )


def largest_eigenvalue(graph: Graph) -> float:
    """``λ_max(H)`` of one mode: dense eigvalsh for small fleets, Lanczos for large ones (bounded
    above by Gershgorin's ``max_i (2 d_i + b_i)`` should it not converge)."""
    if graph.dense:
        return float(np.linalg.eigvalsh(graph.H)[-1]) if graph.n else 0.0
    from scipy.sparse.linalg import ArpackNoConvergence, eigsh

    try:
        return float(eigsh(graph.H, k=1, which="LA", tol=1e-8, return_eigenvectors=False)[0])
    except ArpackNoConvergence:
        return float(np.max(2 * graph.degree + graph.b))


def _assumption(topology: Topology, graphs: tuple[Graph, ...]) -> AssumptionCheck:
    if topology.schedule is None:
        name, g = "Assumption 2", graphs[0]
    else:
        cycle = sorted(set(topology.schedule.sequence))
        name, g = "Assumption 3", union_graph([graphs[k] for k in cycle])
    # Smallest eigenvalue of the (union) H: the quantity Lemma 3 makes positive.
    lam = float(np.linalg.eigvalsh(g.dense_H())[0]) if g.n <= 2000 else float("nan")
    unreachable = tuple(topology.followers[i] for i in g.unreachable)
    return AssumptionCheck(name=name, holds=not unreachable, lambda_min=lam, unreachable=unreachable)


def analyze(topology: Topology) -> Analysis:
    """Graph matrices, spectra, λ0 and the paper's assumption for a topology.

    Does not raise when the assumption fails (so it can be reported); see :func:`check_assumptions`.
    """
    graphs = topology_graphs(topology)
    modes = tuple(mode_spectrum(g, topology.followers) for g in graphs)
    candidates = [(m.lambda_min, m.name) for m in modes if m.lambda_min is not None]
    lambda0, lambda0_mode = min(candidates) if candidates else (float("nan"), "")
    return Analysis(
        topology=topology,
        graphs=graphs,
        modes=modes,
        lambda0=float(lambda0),
        lambda0_mode=lambda0_mode,
        assumption=_assumption(topology, graphs),
    )


def check_assumptions(analysis: Analysis) -> None:
    """Raise :class:`TopologyError` when Assumption 2 (fixed) or 3 (switching) fails.

    The message names the file, the YAML path to change and the unreachable followers.
    """
    a = analysis.assumption
    if not a.holds:
        raise TopologyError(assumption_message(analysis.topology, a.unreachable))
