"""Stage 3 — spectra of the structure matrices, λ_min and λ̄ (79), Assumptions 2 and 3 (SPEC A1).

Each mode's spectrum is assembled from its connected components (the paper's "subpart graphs"):
a component with a pinned node has ``H^p ≻ 0``; one without has ``H^p = L^p`` with exactly one zero
eigenvalue (eigenvector 1 on the component). That zero is known from the graph, so it is reported
as an exact ``0.0`` rather than as whatever rounding leaves of it; every other eigenvalue is positive.

Scale. Components of up to ``SPECTRUM_LIMIT`` followers get their whole spectrum (dense
``eigvalsh``, batched over components of equal size). Larger ones get their extremes only (see
:func:`extreme_eigenvalues`): chains, rings and other thin graphs by one sparse factorisation
(inverse iteration, shift-invert), wide ones (2-D and 3-D networks, random graphs) by Lanczos on
``s I − H^p``; the structural zero of an unpinned component is projected out exactly
(``x ↦ x − mean(x)·1``). The reported ``λ_min`` is a lower bound — the safe side for λ0: for a
pinned component a Collatz–Wielandt bound, which holds whether or not an iteration converged.
``analyze(..., full_spectrum=True)`` lists every eigenvalue of every component.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Topology
from .errors import TopologyError
from .resources import check_dense_spectrum
from .topology import Component, Graph, assumption_message, blocks, topology_graphs, union_graph

SPECTRUM_LIMIT = 2000  # followers per component: up to this many, the whole spectrum (dense eigvalsh)
LANCZOS_TOL = 1e-10  # relative accuracy asked of ARPACK (and of the inverse-iteration bracket)
LANCZOS_RESTARTS = 30  # ARPACK restarts for λ_max before falling back to Gershgorin's bound
INVERSE_STEPS = 200  # inverse-iteration steps on the Collatz–Wielandt bracket
ENVELOPE_LIMIT = 2e7  # RCM envelope entries (x 8 B) up to which a component is factorised ...
ENVELOPE_FLOPS = 5e9  # ... and its factorisation work (Σ row width²)
SHIFT = 1e-8  # relative shift that makes an unpinned L^p invertible
BATCH_ENTRIES = 2**24  # matrix entries per batched eigvalsh (128 MB of float64)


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
        chunk = max(1, BATCH_ENTRIES // (s * s))
        for start in range(0, len(idx), chunk):
            part = idx[start:start + chunk]
            lam = np.linalg.eigvalsh(blocks(graph, np.stack([comps[k].nodes for k in part])))
            out.update(zip(part, lam))
    return [out[k] for k in range(len(comps))]


def _envelope_factor(H):
    """Sparse LU of ``H`` in reverse Cuthill–McKee order when its envelope is small, else None.

    Without pivoting the factor's fill stays inside the envelope, so its memory and time are known
    before factorising: chains and rings factor in O(n), 3-D networks do not and go to Lanczos.
    """
    from scipy.sparse.csgraph import reverse_cuthill_mckee
    from scipy.sparse.linalg import splu

    p = reverse_cuthill_mckee(H.tocsr(), symmetric_mode=True)
    Hp = H.tocsr()[p][:, p]
    width = np.arange(Hp.shape[0]) - np.minimum.reduceat(Hp.indices, Hp.indptr[:-1])
    width = np.maximum(width, 0).astype(float)
    if width.sum() > ENVELOPE_LIMIT or (width**2).sum() > ENVELOPE_FLOPS:
        return None
    lu = splu(Hp.tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    inverse = np.empty_like(p)
    inverse[p] = np.arange(p.size)
    return lambda x: lu.solve(np.ascontiguousarray(x[p]))[inverse]


def _highest(H) -> float:
    """``λ_max`` by Lanczos, or Gershgorin's bound ``max 2 H_ii`` when Lanczos is slow (clustered
    tops of long chains); used for reporting only — certificates use the bound itself."""
    from scipy.sparse.linalg import ArpackNoConvergence, eigsh

    try:
        return float(eigsh(H, k=1, which="LA", tol=1e-8, maxiter=LANCZOS_RESTARTS, return_eigenvectors=False)[0])
    except ArpackNoConvergence:
        return float(np.max(2 * H.diagonal()))


def _pinned_lowest(H, solve) -> float:
    """Collatz–Wielandt bracket of ``λ_min`` under inverse iteration from ``1``: ``H^{-1}`` of an
    irreducible nonsingular M-matrix is entrywise positive, so every iterate is a positive vector
    and ``min_i (Hx)_i/x_i ≤ λ_min ≤ max_i (Hx)_i/x_i`` at every step; stop when they meet."""
    x = np.ones(H.shape[0])
    low = 0.0
    for _ in range(INVERSE_STEPS):
        y = solve(x)
        ratio = x / y  # (H y)_i / y_i
        low, high = max(low, float(ratio.min())), float(ratio.max())
        if high - low <= LANCZOS_TOL * high:
            break
        x = y / np.linalg.norm(y)
    return low


def extreme_eigenvalues(H, pinned: bool) -> tuple[float, float]:
    """Smallest positive and largest eigenvalue of one component's sparse block.

    Parameters
    ----------
    H : scipy.sparse matrix, shape (n, n)
        ``H^p`` of a connected component (symmetric, diagonally dominant).
    pinned : bool
        Whether a node is pinned; if not, the structural zero (eigenvector 1) is projected out.

    Returns
    -------
    lambda_min, lambda_max : float
        ``lambda_min`` is a lower bound. Pinned, ``H^p`` is an irreducible nonsingular M-matrix
        whose smallest eigenvector is positive, and for any ``x > 0`` the Collatz–Wielandt bound
        ``min_i (H x)_i / x_i ≤ λ_min`` holds whether or not an iteration converged. Unpinned, the
        Ritz value less its residual norm. ``lambda_max`` is Lanczos' (or Gershgorin's bound).

    Notes
    -----
    Components whose reverse Cuthill–McKee envelope is small (chains, rings, thin strips) are
    factorised once: pinned, inverse iteration on the Collatz–Wielandt bracket; unpinned,
    shift-invert Lanczos with the ones vector projected out. Their low spectrum is too clustered
    for plain Lanczos (a 10,000-ring needs ~10⁵ iterations). The others (2-D and 3-D networks,
    random graphs) use Lanczos on ``s I − H^p`` (``s`` Gershgorin's bound) and, pinned, the
    Collatz–Wielandt bound of the Ritz vector.
    """
    from scipy.sparse.linalg import LinearOperator, eigsh

    n = H.shape[0]
    s = float(np.max(2 * H.diagonal()))  # Gershgorin: spec(H) ⊂ [0, max 2 H_ii] (H_ii ≥ Σ|offdiag|)
    top = _highest(H)
    shift = 0.0 if pinned else SHIFT * s  # H^p + shift·I is nonsingular
    solve = _envelope_factor(H if pinned else H + shift * _identity(n)) if n > 1 else None
    if solve is not None and pinned:
        return _pinned_lowest(H, solve), top

    def deflate(x):
        x = np.ravel(x)
        return x if pinned else x - x.mean()

    if solve is not None:  # the largest of P (H + shift I)^{-1} P is 1/(λ_min + shift)
        theta, v = eigsh(LinearOperator((n, n), matvec=lambda x: deflate(solve(deflate(x))), dtype=float),
                         k=1, which="LA", tol=LANCZOS_TOL)
        lam = 1.0 / float(theta[0]) - shift
    else:
        theta, v = eigsh(LinearOperator((n, n), matvec=lambda x: s * deflate(x) - H @ deflate(x), dtype=float),
                         k=1, which="LA", tol=LANCZOS_TOL)
        lam = s - float(theta[0])
    v = v[:, 0]
    if pinned:
        x = np.abs(v)
        if x.min() > 0:
            return float(np.min((H @ x) / x)), top
    v = deflate(v)
    v /= np.linalg.norm(v)
    return max(lam - float(np.linalg.norm(H @ v - lam * v)), 0.0), top


def _identity(n: int):
    from scipy.sparse import identity

    return identity(n, format="csr")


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
            low, high = extreme_eigenvalues(graph.H[c.nodes][:, c.nodes], c.pinned)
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
    above by Gershgorin's ``max_i (2 d_i + b_i)`` should it not converge)."""
    if graph.dense:
        return float(np.linalg.eigvalsh(graph.H)[-1]) if graph.n else 0.0
    return _highest(graph.H)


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
    return AssumptionCheck(name=name, holds=not unreachable, lambda_min=float(lam), unreachable=unreachable)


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
    if not a.holds:
        raise TopologyError(assumption_message(analysis.topology, a.unreachable))
