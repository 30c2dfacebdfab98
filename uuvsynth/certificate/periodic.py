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
one is never formed: each mode's eigendecomposition on it gives exact modal transitions
(:mod:`uuvsynth.certificate.modal`), and ρ(Φ) is found by the one ARPACK helper acting on vectors
(:mod:`uuvsynth.certificate.radius`, which states its policy and what an early stop proves); a ρ it
cannot resolve is not certified, and says what is known. The dwell map reuses the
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
from .modal import ModalStep, modal_parts
from .radius import Method, Radius, arnoldi_radius, dense_radius, stability_limit

JSR_PRODUCTS = 4096  # most products the all-orders bound of a random schedule may enumerate
DENSE_MONODROMY = 200  # followers per union component: dense 3n × 3n transitions up to this many
DWELL_DENSE = 24  # followers per union component: the dwell map's dense expm up to this many, modal above


@dataclass(frozen=True)
class Monodromy:
    """One-period monodromy of the observer and tracking error systems (A7.4).

    Attributes
    ----------
    obs, ctl : Radius
        Spectral radii of Φ_obs (3N × 3N) and Φ_ctl (2N × 2N), and how they were obtained.
    period : float
        Σ τ_k (s).
    """

    obs: Radius
    ctl: Radius
    period: float

    @property
    def rho_obs(self) -> float | None:
        """ρ(Φ_obs); None when not resolved."""
        return self.obs.rho

    @property
    def rho_ctl(self) -> float | None:
        return self.ctl.rho

    @property
    def method(self) -> Method:
        """``DENSE`` when every union component is small, else ``MODAL_ARNOLDI`` (for both radii)."""
        return self.obs.method

    @property
    def limit(self) -> float:
        """What ρ must stay below (:func:`uuvsynth.certificate.radius.stability_limit`)."""
        return stability_limit(self.method)

    @property
    def rate_obs(self) -> float | None:
        """``ln ρ_obs / period`` (1/s): negative when the error decays; None when not resolved."""
        return _rate(self.obs.rho, self.period)

    @property
    def rate_ctl(self) -> float | None:
        return _rate(self.ctl.rho, self.period)

    @property
    def description(self) -> str:
        """The method, and what an early stop or an unresolved ρ leaves known."""
        notes = []
        for key, r in (("obs", self.obs), ("ctl", self.ctl)):
            if r.bound is not None:
                notes.append(f"ρ_{key} ≥ {r.bound:.6g} from a verified eigenpair (residual {r.residual:.1e}, "
                             f"{r.products:,} products; stopped early, never certifies)")
            elif r.rho is None and r.why != NOT_COMPUTED:
                notes.append(f"ρ_{key} {r.unresolved()}")
        return self.method.value + "".join(f"; {n}" for n in notes)


def _rate(rho: float | None, period: float) -> float | None:
    return None if rho is None else float(np.log(rho) / period)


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


NOT_COMPUTED = "not computed: ρ_obs already fails"  # a search's ρ_ctl once ρ_obs is not below the limit


def worst(radii) -> Radius:
    """The larger of several radii of one error system (union components); an unresolved one wins."""
    radii = list(radii)
    method = Method.MODAL_ARNOLDI if any(r.method is Method.MODAL_ARNOLDI for r in radii) else Method.DENSE
    products = sum(r.products for r in radii)
    size = sum(r.size for r in radii)
    open_ = [r for r in radii if r.rho is None]
    if open_:
        return Radius(None, method, size, products, why=open_[0].why)
    top = max(radii, key=lambda r: r.rho)
    return Radius(top.rho, method, size, products, top.bound, top.residual)


class _Periods:
    """A cyclic schedule's union components, factored once for evaluation at any dwells.

    Union components of up to ``dense_limit`` followers are batched by size for dense ``expm``;
    each larger one keeps every mode's eigendecomposition on it (:func:`modal_parts`), so a new
    dwell costs only 3 × 3 exponentials and Arnoldi's products (the dwell map evaluates many).
    """

    def __init__(self, graphs: tuple[Graph, ...], sequence, dense_limit: int):
        self.graphs, self.sequence = graphs, tuple(sequence)
        by_size: dict[int, list[np.ndarray]] = {}
        for c in _union_components(graphs, sequence):
            by_size.setdefault(c.size, []).append(c)
        self.dense = [np.stack(g) for size, g in by_size.items() if size <= dense_limit]
        self.modal = [(nodes, {m: modal_parts(graphs[m], nodes) for m in set(sequence)})
                      for size, g in by_size.items() if size > dense_limit for nodes in g]

    def radii(self, L_s: np.ndarray, K_s: np.ndarray, dwell, search: bool = False) -> tuple[Radius, Radius]:
        """ρ(Φ_obs), ρ(Φ_ctl) for one dwell per sequence entry.

        ``search``: only whether both are below the limit matters, so ρ_ctl of a large component is
        not computed once ρ_obs is not (it costs as much again), and ARPACK stops after its first
        attempt (:func:`uuvsynth.certificate.radius.arnoldi_radius`, ``thorough=False``). Without a
        search, once ρ_obs is refuted the verdict is decided, and every radius still to come is
        ARPACK's first answer, unconfirmed (it can only raise a maximum that already fails).
        """
        dwell = np.asarray(dwell, dtype=float)
        limit = stability_limit(Method.MODAL_ARNOLDI)
        found: dict[str, list[Radius]] = {"obs": [], "ctl": []}
        for group in self.dense:
            obs, ctl = _transitions(self.graphs, self.sequence, L_s, K_s, dwell[None, :], group)
            for key, factors in (("obs", obs), ("ctl", ctl)):
                found[key].append(Radius(float(dense_radius(_period_product(factors)).max()), Method.DENSE,
                                         group.shape[0] * factors[0].shape[-1]))
        for nodes, parts in self.modal:
            for key, (A, G) in (("obs", observer_parts(L_s)), ("ctl", controller_parts(K_s))):
                so_far = worst(found["obs"]) if found["obs"] else None
                refuted = so_far is not None and not (so_far.rho is not None and so_far.rho < limit)
                if search and refuted:
                    found[key].append(Radius(None, Method.MODAL_ARNOLDI, why=NOT_COMPUTED))
                    continue
                steps = [ModalStep(parts[m], A, G, tau) for m, tau in zip(self.sequence, dwell)]
                found[key].append(arnoldi_radius(lambda x, steps=steps: _apply(steps, x), A.shape[0] * nodes.size,
                                                 thorough=not (search or refuted), method=Method.MODAL_ARNOLDI))
        return worst(found["obs"]), worst(found["ctl"])


def _apply(steps: list[ModalStep], x: np.ndarray) -> np.ndarray:
    """The period's product of modal steps on a vector (the first step acts first)."""
    for step in steps:
        x = step(x)
    return x


def schedule_monodromy(graphs: tuple[Graph, ...], schedule: Schedule, L_s: np.ndarray, K_s: np.ndarray) -> Monodromy:
    """Exact one-period test of a cyclic schedule over the given mode graphs (A7.4).

    Raises
    ------
    TopologyError
        A mode component of a large union component exceeds ``COMPONENT_LIMIT`` followers.
    """
    periods = _Periods(graphs, schedule.sequence, DENSE_MONODROMY)
    obs, ctl = periods.radii(L_s, K_s, schedule.dwell)
    return Monodromy(obs, ctl, period=schedule.period)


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
    (factored once for the whole grid), where a dwell is stable when ρ is below the limit of
    ARPACK's radii (:func:`~uuvsynth.certificate.radius.stability_limit`).
    """
    sched = analysis.topology.schedule
    dwell = np.asarray(dwell, dtype=float)
    periods = _Periods(analysis.graphs, sched.sequence, DWELL_DENSE)
    limit = stability_limit(Method.MODAL_ARNOLDI if periods.modal else Method.DENSE)
    start = time.perf_counter()
    done, rho = [], []
    for k in _coarse_to_fine(dwell.size):
        if budget is not None and done and time.perf_counter() - start > budget:
            break
        radii = periods.radii(L_s, K_s, np.full(len(sched.sequence), dwell[k]), search=budget is not None)
        rho.append([np.nan if r.rho is None else r.rho for r in radii])  # NaN: not resolved (or not computed)
        done.append(k)
    order = np.argsort(done)
    grid, (rho_obs, rho_ctl) = dwell[np.array(done)[order]], np.array(rho)[order].T
    stable = stable_ranges(grid, (rho_obs < limit) & (rho_ctl < limit))  # NaN is not stable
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
