"""certificate — switching schedules: one-period transition matrices and what they prove (SPEC A7.4–A7.5).

For a cyclic schedule ``σ_1..σ_M`` with dwells ``τ_1..τ_M`` the estimation and tracking errors
over one period are ``Φ_obs = Π_{k=M..1} expm((I_N ⊗ A_s − H_σk ⊗ L_s C_s) τ_k)`` and likewise
``Φ_ctl``; the full error system is block triangular, so ``ρ(Φ_obs) < 1`` and ``ρ(Φ_ctl) < 1``
decide its stability exactly — joint connectivity alone does not. A random-order schedule gets a
sufficient test instead: every product of ``m`` transitions contracts in the 2-norm (a bound on
the joint spectral radius). The dwell-time map is ρ over a grid of common dwell times.

Scale. Nodes in different components of the union over the sequence never interact, so Φ is block
diagonal over those union components and ρ is the largest over them. A union component of up to
``DENSE_MONODROMY`` followers gets dense ``expm`` (batched over components of equal size). A larger
one is never formed: each mode's eigendecomposition on it gives exact modal transitions, and ρ(Φ)
is found by Arnoldi acting on vectors (:mod:`uuvsynth.certificate.arnoldi`, which states what an
early stop proves); a ρ it cannot resolve is NaN, not certified. The dwell map reuses the
eigendecompositions over its whole grid and may be given a time budget.

NumPy only up to ``DENSE_MONODROMY`` followers (:func:`uuvsynth.lmi.channel.expm`), so deployed gains of
small fleets are re-certified without SciPy.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from ..errors import TopologyError
from ..graph.topology import Graph, blocks, union_graph
from ..io.config import Schedule
from ..lmi.channel import controller_parts, error_operator, expm, observer_parts
from .arnoldi import ARNOLDI_FIRST, ARNOLDI_MARGIN, _arnoldi_radius, _Modal, _modal_parts
from .arnoldi import reuse_factors as reuse_factors  # certificate.checks imports it from here

JSR_PRODUCTS = 4096  # most products the all-orders bound of a random schedule may enumerate
DENSE_MONODROMY = 200  # followers per union component: dense 3n × 3n transitions up to this many
DWELL_DENSE = 24  # followers per union component: the dwell map's dense expm up to this many, modal above


@dataclass(frozen=True)
class Monodromy:
    """One-period monodromy of the observer and tracking error systems (A7.4).

    Attributes
    ----------
    rho_obs, rho_ctl : float
        Spectral radii of Φ_obs (3N × 3N) and Φ_ctl (2N × 2N).
    period : float
        Σ τ_k (s).
    method : str
        ``"dense"`` (every union component small) or ``"modal Arnoldi"``.
    rate_obs, rate_ctl : float
        ``ln ρ / period`` (1/s): negative when the error decays.
    """

    rho_obs: float
    rho_ctl: float
    period: float
    method: str = "dense"

    @property
    def limit(self) -> float:
        """What ρ must stay below: 1, less a margin for Arnoldi's inexact ρ."""
        return 1.0 if self.method == "dense" else 1.0 - ARNOLDI_MARGIN

    @property
    def rate_obs(self) -> float:
        return float(np.log(self.rho_obs) / self.period)

    @property
    def rate_ctl(self) -> float:
        return float(np.log(self.rho_ctl) / self.period)


@dataclass(frozen=True)
class DwellMap:
    """ρ(Φ_obs), ρ(Φ_ctl) of the cyclic sequence for a common dwell time τ per entry (A7.5).

    Attributes
    ----------
    dwell : ndarray, shape (G,)
        Common dwell times (s).
    rho_obs, rho_ctl : ndarray, shape (G,)
    stable : tuple of (float, float)
        Closed ranges of the grid where both radii are below 1.
    complete : bool
        False when a budget cut the search short: ``dwell`` is then a coarser subset of the
        ``requested`` grid, evenly spread over it.
    requested : int
        Dwells asked for.
    seconds : float
        Wall time of the search.
    """

    dwell: np.ndarray
    rho_obs: np.ndarray
    rho_ctl: np.ndarray
    stable: tuple[tuple[float, float], ...]
    complete: bool = True
    requested: int = 0
    seconds: float = 0.0


def _radius(M: np.ndarray) -> np.ndarray:
    """Spectral radius over the last two axes."""
    return np.max(np.abs(np.linalg.eigvals(M)), axis=-1)


def _transitions(graphs: tuple[Graph, ...], sequence, L_s, K_s, dwell: np.ndarray, nodes: np.ndarray | None = None):
    """expm of each sequence entry's error matrices, for each dwell in ``dwell`` (shape (G, k)).

    With ``nodes`` (B, s), the blocks on those node sets (union components), shape (B, G, ·, ·);
    without, the whole fleet, shape (G, ·, ·).
    """
    obs, ctl = [], []
    for k, mode in enumerate(sequence):
        H = graphs[mode].dense_H()[None] if nodes is None else blocks(graphs[mode], nodes)
        tau = dwell[:, k][None, :, None, None]
        for out, (A, G) in ((obs, observer_parts(L_s)), (ctl, controller_parts(K_s))):
            E = expm(error_operator(H, A, G)[:, None] * tau)
            out.append(E[0] if nodes is None else E)
    return obs, ctl


def _period_product(factors: list[np.ndarray]) -> np.ndarray:
    """Π_{k=M..1} factors[k] (the first entry acts first), batched over the leading axes."""
    out = factors[0]
    for F in factors[1:]:
        out = F @ out
    return out


def _union_components(graphs: tuple[Graph, ...], sequence) -> list[np.ndarray]:
    """Node sets of the components of the union over the sequence's modes (they never interact)."""
    union = union_graph([graphs[k] for k in sorted(set(sequence))])
    return [c.nodes for c in union.components]


def _worst(a: float, b: float) -> float:
    """The larger radius; NaN (not resolved) wins over any number."""
    return float("nan") if np.isnan(a) or np.isnan(b) else max(a, b)


class _Periods:
    """A cyclic schedule's union components, factored once for evaluation at any dwells.

    Union components of up to ``dense_limit`` followers are batched by size for dense ``expm``;
    each larger one keeps every mode's eigendecomposition on it (:func:`_modal_parts`), so a new
    dwell costs only 3 × 3 exponentials and Arnoldi's products (the dwell map evaluates many).
    """

    def __init__(self, graphs: tuple[Graph, ...], sequence, dense_limit: int):
        self.graphs, self.sequence = graphs, tuple(sequence)
        by_size: dict[int, list[np.ndarray]] = {}
        for c in _union_components(graphs, sequence):
            by_size.setdefault(c.size, []).append(c)
        self.dense = [np.stack(g) for size, g in by_size.items() if size <= dense_limit]
        self.modal = [(nodes, {m: _modal_parts(graphs[m], nodes) for m in set(sequence)})
                      for size, g in by_size.items() if size > dense_limit for nodes in g]

    def radii(self, L_s: np.ndarray, K_s: np.ndarray, dwell, search: bool = False) -> tuple[float, float, str]:
        """ρ(Φ_obs), ρ(Φ_ctl) for one dwell per sequence entry, and the method's description.

        ``search``: only whether both are below 1 matters, so ρ_ctl of a large component is left
        NaN once ρ_obs is not (it costs as much again), and Arnoldi gets ``ARNOLDI_FIRST`` restarts.
        """
        dwell = np.asarray(dwell, dtype=float)
        rho = {"obs": 0.0, "ctl": 0.0}
        for group in self.dense:
            obs, ctl = _transitions(self.graphs, self.sequence, L_s, K_s, dwell[None, :], group)
            rho["obs"] = _worst(rho["obs"], float(_radius(_period_product(obs)).max()))
            rho["ctl"] = _worst(rho["ctl"], float(_radius(_period_product(ctl)).max()))
        notes = []
        for nodes, parts in self.modal:
            for key, (A, G) in (("obs", observer_parts(L_s)), ("ctl", controller_parts(K_s))):
                if search and not rho["obs"] < 1.0 - ARNOLDI_MARGIN:
                    rho[key] = float("nan")
                    continue
                steps = [_Modal(parts[m], A, G, tau) for m, tau in zip(self.sequence, dwell)]
                r = _arnoldi_radius(steps, A.shape[0] * nodes.size, ARNOLDI_FIRST if search else None)
                rho[key] = _worst(rho[key], r.rho)
                if r.early:
                    notes.append(f"ρ_{key} ≥ {r.rho:.6g} from a verified eigenpair (residual {r.residual:.1e}, "
                                 f"{r.products:,} products; stopped early, never certifies)")
                elif np.isnan(r.rho):
                    notes.append(f"ρ_{key} not resolved in {r.products:,} products")
        method = "modal Arnoldi" if self.modal else "dense"
        return rho["obs"], rho["ctl"], method + "".join(f"; {n}" for n in notes)


def schedule_monodromy(graphs: tuple[Graph, ...], schedule: Schedule, L_s: np.ndarray, K_s: np.ndarray) -> Monodromy:
    """Exact one-period test of a cyclic schedule over the given mode graphs (A7.4).

    Raises
    ------
    TopologyError
        A mode component of a large union component exceeds ``MODAL_LIMIT`` followers.
    """
    periods = _Periods(graphs, schedule.sequence, DENSE_MONODROMY)
    rho_obs, rho_ctl, method = periods.radii(L_s, K_s, schedule.dwell)
    return Monodromy(rho_obs=rho_obs, rho_ctl=rho_ctl, period=schedule.period, method=method)


def monodromy(analysis, L_s: np.ndarray, K_s: np.ndarray) -> Monodromy:
    """Exact one-period test of the analysed topology's cyclic schedule (A7.4).

    ``Φ_obs = Π_{k=M..1} expm((I_N ⊗ A_s − H_σk ⊗ L_s C_s) τ_k)``, likewise ``Φ_ctl``.
    """
    return schedule_monodromy(analysis.graphs, analysis.topology.schedule, L_s, K_s)


def _largest_union(graphs: tuple[Graph, ...], sequence) -> int:
    """Followers in the largest component of the union over the sequence's modes."""
    return max(c.size for c in _union_components(graphs, sequence))


def _require_dense(graphs: tuple[Graph, ...], sequence, what: str) -> None:
    big = _largest_union(graphs, sequence)
    if big > DENSE_MONODROMY:
        raise TopologyError(f"{what} multiplies dense transition matrices and handles union components of up to "
                            f"{DENSE_MONODROMY} followers; this one has {big:,}")


def all_orders_bound(graphs: tuple[Graph, ...], schedule: Schedule, L_s: np.ndarray,
                     K_s: np.ndarray) -> tuple[float, float, int]:
    """Upper bound on the joint spectral radius of the schedule's transition matrices (random order).

    For the longest product length ``m`` with ``M^m ≤ JSR_PRODUCTS``, returns
    ``max ‖Π‖₂^(1/m)`` over all products of ``m`` entries, for the observer and the tracking error,
    and ``m``. A value below 1 proves convergence for every order of the entries; above 1 proves
    nothing.
    """
    _require_dense(graphs, schedule.sequence, "the all-orders bound")
    obs, ctl = _transitions(graphs, schedule.sequence, L_s, K_s, np.asarray(schedule.dwell)[None, :])
    entries = len(schedule.sequence)
    m = max(1, int(np.floor(np.log(JSR_PRODUCTS) / np.log(max(entries, 2)))))
    bounds = []
    for mats in (np.stack([o[0] for o in obs]), np.stack([c[0] for c in ctl])):
        prods = mats
        for _ in range(m - 1):  # all products of length m, built by one more factor at a time
            prods = (mats[:, None] @ prods[None]).reshape(-1, *mats.shape[1:])
        bounds.append(float(np.max(np.linalg.norm(prods, ord=2, axis=(1, 2))) ** (1.0 / m)))
    return bounds[0], bounds[1], m


def _coarse_to_fine(count: int) -> np.ndarray:
    """Indices ``0..count-1`` ordered so that every prefix spreads evenly over the range: the
    middle, the quarters, the eighths, …, the ends last (a search cut short is a coarser map, not a
    shorter one; the shortest dwells, where Φ ≈ I and Arnoldi converges slowest, come last)."""
    order, denom = [], 2
    while denom < 2 * count:
        order += [round((count - 1) * k / denom) for k in range(1, denom, 2)]
        denom *= 2
    return np.array(list(dict.fromkeys([*order, *range(count)])), dtype=int)


def dwell_map(analysis, L_s: np.ndarray, K_s: np.ndarray, dwell: np.ndarray, budget: float | None = None) -> DwellMap:
    """ρ(Φ_obs) and ρ(Φ_ctl) of the cyclic sequence with one common dwell time per entry.

    Parameters
    ----------
    analysis : Analysis
        Of a switching topology.
    dwell : ndarray, shape (G,)
        Common dwell times to evaluate (s).
    budget : float, optional
        Wall-clock seconds. The grid is evaluated coarse to fine and the search stops once the
        budget is spent; the map then holds the evaluated dwells only and ``complete`` is False.
        With a budget ρ_ctl of a large component is NaN wherever ρ_obs already fails.

    Union components above ``DWELL_DENSE`` followers use the modal transitions and Arnoldi
    (factored once for the whole grid), where a dwell is stable when ρ < 1 − ``ARNOLDI_MARGIN``.
    """
    sched = analysis.topology.schedule
    dwell = np.asarray(dwell, dtype=float)
    periods = _Periods(analysis.graphs, sched.sequence, DWELL_DENSE)
    limit = 1.0 - ARNOLDI_MARGIN if periods.modal else 1.0
    start = time.perf_counter()
    done, rho = [], []
    for k in _coarse_to_fine(dwell.size):
        if budget is not None and done and time.perf_counter() - start > budget:
            break
        rho.append(periods.radii(L_s, K_s, np.full(len(sched.sequence), dwell[k]), search=budget is not None)[:2])
        done.append(k)
    order = np.argsort(done)
    grid, (rho_obs, rho_ctl) = dwell[np.array(done)[order]], np.array(rho)[order].T
    stable = stable_ranges(grid, (rho_obs < limit) & (rho_ctl < limit))  # NaN (not resolved) is not stable
    return DwellMap(grid, rho_obs, rho_ctl, stable, complete=len(done) == dwell.size, requested=dwell.size,
                    seconds=time.perf_counter() - start)


def stable_ranges(grid: np.ndarray, ok: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Closed ranges of ``grid`` over which ``ok`` holds."""
    out = []
    for good, run in itertools.groupby(range(grid.size), key=lambda i: ok[i]):
        idx = list(run)
        if good:
            out.append((float(grid[idx[0]]), float(grid[idx[-1]])))
    return tuple(out)
