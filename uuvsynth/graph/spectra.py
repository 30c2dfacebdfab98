"""graph — spectra of the structure matrices, λ_min and λ̄ (79), Assumptions 2 and 3 (SPEC A1).

Each mode's spectrum is assembled from its connected components (the paper's "subpart graphs"):
a component with a pinned node has ``H^p ≻ 0``; one without has ``H^p = L^p`` with exactly one zero
eigenvalue (eigenvector 1 on the component). That zero is known from the graph, so it is reported
as an exact ``0.0`` rather than as whatever rounding leaves of it; every other eigenvalue is positive.

Scale. Components of up to ``SPECTRUM_LIMIT`` followers get their whole spectrum (dense
``eigvalsh``, batched over components of equal size). Larger ones get their extremes only, a
verified ``λ_min`` and Lanczos' ``λ_max`` (:func:`uuvsynth.graph.extremes.extreme_eigenvalues`;
a bound that cannot be verified raises :class:`SpectrumError`, exit 3, never a verdict about the topology).
``analyze(..., full_spectrum=True)`` lists every eigenvalue of every component.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import TopologyError
from ..io.config import Topology
from ..io.resources import check_dense_spectrum
from .extremes import extreme_eigenvalues, highest
from .signals import admissible
from .topology import Component, Graph, assumption_message, blocks, topology_graphs, union_graph

SPECTRUM_LIMIT = 2000  # followers per component: up to this many, the whole spectrum (dense eigvalsh)
EIGVALSH_ENTRIES = 2**24  # matrix entries per batched eigvalsh (128 MB of float64)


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
    eigenvalues : ndarray, shape (len(nodes),), or None
        Ascending; the first is exactly 0.0 when ``pinned`` is False. None for a component larger
        than ``SPECTRUM_LIMIT`` (only its extremes are computed).
    lambda_min : float or None
        Smallest positive eigenvalue; None for a single follower without pin (spectrum {0}).
    lambda_max : float
        Largest eigenvalue.
    """

    nodes: np.ndarray
    names: tuple[str, ...]
    pinned: bool
    eigenvalues: np.ndarray | None
    lambda_min: float | None
    lambda_max: float

    @property
    def size(self) -> int:
        return int(self.nodes.size)

    @property
    def positive(self) -> np.ndarray | None:
        """The eigenvalues λ > 0 (all but the structural zero of an unpinned component), or None."""
        if self.eigenvalues is None:
            return None
        return self.eigenvalues if self.pinned else self.eigenvalues[1:]


@dataclass(frozen=True)
class ModeSpectrum:
    """Spectrum of one mode's H.

    Attributes
    ----------
    name : str
    eigenvalues : ndarray, shape (N,), or None
        spec(H), ascending, with exact zeros for unpinned components; None when a component is
        larger than ``SPECTRUM_LIMIT``.
    positive : ndarray or None
        The eigenvalues λ > 0, ascending: the ones the gains must stabilise (SPEC A7.2).
    components : tuple of ComponentSpectrum
    lambda_min : float or None
        Smallest positive eigenvalue (79); None when the mode has none (no edge reaches the leader and
        no follower has a neighbour).
    lambda_max : float
        Largest eigenvalue (0 for a mode without links or pins).
    """

    name: str
    eigenvalues: np.ndarray | None
    positive: np.ndarray | None
    components: tuple[ComponentSpectrum, ...]
    lambda_min: float | None
    lambda_max: float

    @property
    def size(self) -> int:
        """Number of followers."""
        return sum(c.size for c in self.components)

    @property
    def zero_count(self) -> int:
        """Zero eigenvalues: one per component the leader does not reach."""
        return sum(not c.pinned for c in self.components)

    @property
    def count(self) -> int:
        """Positive eigenvalues."""
        return self.size - self.zero_count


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
    window : str or None
        ``order: any``: why no admissible signal exists though the union reaches everyone (the window
        is too short for any jointly connected block); None otherwise.
    """

    name: str
    holds: bool
    lambda_min: float
    unreachable: tuple[str, ...]
    window: str | None = None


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

    @property
    def listed(self) -> bool:
        """Whether every mode's whole spectrum is known (else only its extremes)."""
        return all(m.eigenvalues is not None for m in self.modes)


def _dense_spectra(graph: Graph, comps: list[Component]) -> list[np.ndarray]:
    """Whole spectra of small components, batched by size."""
    out: dict[int, np.ndarray] = {}
    by_size: dict[int, list[int]] = {}
    for k, c in enumerate(comps):
        by_size.setdefault(c.size, []).append(k)
    for s, idx in by_size.items():
        chunk = max(1, EIGVALSH_ENTRIES // (s * s))
        for start in range(0, len(idx), chunk):
            part = idx[start:start + chunk]
            lam = np.linalg.eigvalsh(blocks(graph, np.stack([comps[k].nodes for k in part])))
            out.update(zip(part, lam))
    return [out[k] for k in range(len(comps))]


def mode_spectrum(graph: Graph, names: tuple[str, ...], full: bool = False) -> ModeSpectrum:
    """Spectrum of one mode, assembled component by component (paper Example 1).

    Parameters
    ----------
    graph : Graph
    names : tuple of str
        Follower names.
    full : bool
        Whole spectra of every component, however large (dense: O(n³) per component).
    """
    comps = list(graph.components)
    if full:
        check_dense_spectrum(f"mode {graph.name}", max(c.size for c in comps))
    small = [k for k, c in enumerate(comps) if full or c.size <= SPECTRUM_LIMIT]
    spectra: list[np.ndarray | None] = [None] * len(comps)
    for k, lam in zip(small, _dense_spectra(graph, [comps[k] for k in small]) if small else []):
        spectra[k] = lam
    out = []
    for c, lam in zip(comps, spectra):
        if lam is not None:
            if not c.pinned:
                lam[0] = 0.0  # the structural zero of L^p, eigenvector 1 on the component
            positive = lam if c.pinned else lam[1:]
            low, high = (float(positive[0]) if positive.size else None), float(lam[-1])
        else:
            where = f"mode {graph.name}: the {c.size}-follower component of '{names[c.nodes[0]]}'"
            low, high = extreme_eigenvalues(graph.H[c.nodes][:, c.nodes], c.pinned, where)
        out.append(ComponentSpectrum(c.nodes, tuple(names[i] for i in c.nodes), c.pinned, lam, low, high))
    listed = all(c.eigenvalues is not None for c in out)
    lows = [c.lambda_min for c in out if c.lambda_min is not None]
    return ModeSpectrum(
        name=graph.name,
        eigenvalues=np.sort(np.concatenate([c.eigenvalues for c in out])) if listed else None,
        positive=np.sort(np.concatenate([c.positive for c in out])) if listed else None,
        components=tuple(out),
        lambda_min=min(lows) if lows else None,
        lambda_max=max((c.lambda_max for c in out), default=0.0),
    )


def largest_eigenvalue(graph: Graph) -> float:
    """``λ_max(H)`` of one mode: dense eigvalsh for small fleets, Lanczos for large ones (bounded
    above by :func:`~uuvsynth.graph.kernel.gershgorin` should it not converge)."""
    if graph.dense:
        return float(np.linalg.eigvalsh(graph.H)[-1]) if graph.n else 0.0
    return highest(graph.H)


def _assumption(topology: Topology, graphs: tuple[Graph, ...], modes: tuple[ModeSpectrum, ...]) -> AssumptionCheck:
    if topology.schedule is None:
        name, g, spectrum = "Assumption 2", graphs[0], modes[0]
    else:
        cycle = sorted(set(topology.schedule.sequence))
        name, g = "Assumption 3", union_graph([graphs[k] for k in cycle])
        spectrum = mode_spectrum(g, topology.followers)
    unreachable = tuple(topology.followers[i] for i in g.unreachable)
    # Smallest eigenvalue of the (union) H: the quantity Lemma 3 makes positive.
    lam = 0.0 if unreachable else (spectrum.lambda_min or 0.0)
    window = None
    sched = topology.schedule
    if sched is not None and sched.order == "any" and not unreachable and not admissible(graphs, sched).states:
        window = (f"no signal of the schedule's modes and dwells (and follows rules) can be cut into jointly "
                  f"connected blocks of at most {sched.window:g} s")
    return AssumptionCheck(name=name, holds=not unreachable and window is None, lambda_min=float(lam),
                           unreachable=unreachable, window=window)


def analyze(topology: Topology, full_spectrum: bool = False) -> Analysis:
    """Graph matrices, spectra, λ0 and the paper's assumption for a topology.

    Parameters
    ----------
    topology : Topology
    full_spectrum : bool
        List every eigenvalue of every component, however large (else only the extremes of
        components above ``SPECTRUM_LIMIT`` followers).

    Does not raise when the assumption fails (so it can be reported); see :func:`check_assumptions`.
    """
    graphs = topology_graphs(topology)
    modes = tuple(mode_spectrum(g, topology.followers, full_spectrum) for g in graphs)
    candidates = [(m.lambda_min, m.name) for m in modes if m.lambda_min is not None]
    lambda0, lambda0_mode = min(candidates) if candidates else (float("nan"), "")
    return Analysis(
        topology=topology,
        graphs=graphs,
        modes=modes,
        lambda0=float(lambda0),
        lambda0_mode=lambda0_mode,
        assumption=_assumption(topology, graphs, modes),
    )


def check_assumptions(analysis: Analysis) -> None:
    """Raise :class:`TopologyError` when Assumption 2 (fixed) or 3 (switching) fails.

    The message names the file, the YAML path to change and the unreachable followers.
    """
    a = analysis.assumption
    if a.window is not None:
        raise TopologyError(f"{analysis.topology.source}: schedule.window: {a.window}; lengthen the window")
    if not a.holds:
        raise TopologyError(assumption_message(analysis.topology, a.unreachable))
