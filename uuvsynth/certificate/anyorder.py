"""certificate — every admissible switching order (SPEC A7.6): the worst growth rate, bounded from both sides.

The paper's Theorem 2 is about any switching signal its Assumption 3 admits; ``order: any`` declares
that set (:mod:`uuvsynth.graph.signals`: dwells, a window, which mode may follow which). For each
error system — the DESO's estimation error (59), the tracking error (61) under (57), the tracking
error under the comparison law (101) — this module bounds the worst exponential growth rate over
every admissible signal, ``lower ≤ sup_σ limsup (1/t) ln ‖x(t)‖ ≤ upper`` (1/s):

* **lower** — an explicit admissible periodic signal (a cycle of the automaton from a block's start
  back to it, repeated) and the exact spectral radius ρ of its one-period product of piece maps
  ``expm(F_σ τ)``: the rate ``ln ρ / period`` is attained by that signal. The search goes through the
  cycles of up to ``CYCLE_PIECES`` pieces, shortest first, then longer ones along the fastest-growing
  paths (:func:`_beam`). The signal is reported as a cyclic
  ``schedule:`` whose monodromy (:mod:`uuvsynth.certificate.periodic`) is this ρ.
* **upper** — a path-complete quadratic Lyapunov function (Ahmadi, Jungers, Parrilo and
  Roozbehani, 2014): one matrix ``P_q ≻ 0`` per state q of the automaton, with
  ``E_ℓᵀ P_q' E_ℓ ⪯ e^{2 r τ_ℓ} P_q`` on every transition ``q —ℓ→ q'`` (``E_ℓ`` the piece's map,
  ``τ_ℓ`` its dwell). Along any admissible signal there is a run, so ``V_q(x) = xᵀ P_q x`` grows by
  at most ``e^{2 r τ}`` per piece: ``‖x(t)‖ ≤ c e^{r t}``. First one common ``P`` is tried (it may suffice
  when every mode alone is stable, e.g. reaches every follower), then one per state. Where they are
  small (``LMI_VARIABLES``) the LMIs are posed in cvxpy (``r`` by bisection, the factors
  ``e^{−2 r τ}`` as parameters: compiled once) and solved by Clarabel; above, or while a gap remains,
  the matrices come from a descent on their Cholesky factors (:func:`_descend`). The bound reported
  is neither method's but the rate the matrices prove, recomputed in NumPy for every transition
  (:func:`proven_rate`), so a wrong or inaccurate solution can only weaken it. A dwell interval is
  covered everywhere: a piece of a cell ``[τ, τ + w]`` is ``expm(F s) expm(F τ)``, ``0 ≤ s ≤ w``, and
  ``‖expm(F s)‖_{P_q'} ≤ e^{μ s}`` with ``μ`` the logarithmic norm of F in ``P_q'``; the
  transition's rate is then the larger of ``r_t`` and ``(r_t τ + μ w)/(τ + w)``.
* **verdict** — certified when upper < 0, refuted when lower ≥ 0 (the signal is the
  counterexample), otherwise undecided: the gap, and what would narrow it (longer cycles, more
  Lyapunov matrices, a longer budget). Once (57)'s lower bound refutes the gains, the other systems'
  upper bounds are not refined (:func:`bounds_of`).

The error systems decouple over the components of the union of the modes in play; each is
bounded on its own and the fleet's rate is the largest. Blocks of more than ``DIMENSION_LIMIT``
states are not attempted (the verdict is then undecided, and says why). The same bounds
apply to any linear system given by its piece maps: the network certificate
(:mod:`uuvsynth.certificate.network.orders`) gives the lifted maps of the loop on the network.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..errors import TopologyError
from ..graph.signals import Automaton, admissible
from ..graph.topology import Graph, blocks, union_graph
from ..lmi.channel import Gains, controller_parts, error_operator, expm, observer_parts

CYCLE_PIECES = 8  # pieces of the longest periodic signal the lower bound tries
CYCLE_LIMIT = 2_000  # periodic signals it tries at most
BEAM, BEAM_PIECES = 32, 32  # then: the paths kept per step, and their pieces, of the search for longer ones
TEXT_PIECES = 8  # pieces of a signal written out in words
TIE = 1e-12  # relative: rates this close are one (ρ of a product and of its repetition differ by rounding)
DIMENSION_LIMIT = 90  # states of a block the upper bound takes (30 followers of (59): 90 × 90 matrices per state)
BUDGET = 60.0  # s for one error system's bounds
SOLVES = 8  # LMI solves of the search on r at most ...
PRECISION = 0.02  # ... or until upper − lower is below this (1/s)
SOLVER_TOL = 1e-9  # Clarabel's tolerances
LMI_VARIABLES = 2_000  # states × n(n+1)/2 above which the LMIs are not posed (an interior point is then too slow)
SHARPNESS = (5.0, 20.0, 80.0, 300.0)  # s: the descent's smooth maxima, from gentle to sharp
DESCENT_STEPS = 300  # L-BFGS iterations per sharpness
START_NOISE = 1e-3  # the perturbation of the descent's starting identity
ROUNDING = 100  # × n ε κ(P): the allowance on the eigenvalues the NumPy check computes

DECISIVE = ("observer", "tracking")  # (57)'s error systems: the verdict's
SYSTEMS = (("observer", "estimation error (59)"), ("tracking", "tracking error (61), law (57)"),
           ("comparison", "tracking error, comparison law (101), not in the verdict"))


@dataclass(frozen=True)
class Witness:
    """A periodic admissible signal: ``pieces`` ((mode index, dwell s), …) repeated, its one-period
    spectral radius ``rho`` and ``rate = ln ρ / period`` (1/s)."""

    pieces: tuple[tuple[int, float], ...]
    rho: float
    period: float

    @property
    def rate(self) -> float:
        return math.log(self.rho) / self.period if self.rho > 0 else -math.inf


def witness_text(w: Witness | None, names) -> str:
    """A periodic signal in words, with the modes' ``names``: ``G2 0.5 s → G1 0.5 s repeated: ρ = 1.179 per 1 s``."""
    if w is None:
        return "no periodic signal tried"
    words = [f"{names[m]} {d:g} s" for m, d in w.pieces]
    if len(words) > TEXT_PIECES:  # the whole signal is in its schedule (witness_schedule)
        words = words[:TEXT_PIECES - 2] + [f"… ({len(words)} pieces)"]
    return f"{' → '.join(words)} repeated: ρ = {w.rho:.4g} per {w.period:g} s ({w.rate:.4g} 1/s)"


def witness_schedule(w: Witness, names) -> dict:
    """The periodic signal as a cyclic ``schedule:`` a topology file can hold (its monodromy is ρ)."""
    return cyclic_document(witness_cycle(w), names)


def cyclic_document(schedule, names=None) -> dict:
    """A cyclic :class:`~uuvsynth.io.modes.Schedule` as the ``schedule:`` of a topology file, with the
    modes' ``names`` (None: their indices)."""
    return {"sequence": [names[m] if names else m for m in schedule.sequence], "dwell": list(schedule.dwell),
            "order": "cyclic"}


def witness_cycle(w: Witness):
    """The periodic signal as a cyclic :class:`~uuvsynth.io.modes.Schedule` (to simulate it, or certify it)."""
    from ..io.modes import Schedule

    return Schedule(sequence=tuple(m for m, _ in w.pieces), dwell=tuple(d for _, d in w.pieces), order="cyclic")


@dataclass(frozen=True)
class Bound:
    """The worst growth rate of one error system over every admissible signal: ``lower ≤ rate ≤ upper`` (1/s).

    Attributes
    ----------
    system : str
        ``"observer"``, ``"tracking"`` or ``"comparison"``.
    lower : float
        Attained by ``witness``.
    upper : float or None
        Proven by the Lyapunov matrices (None: none found within the budget, or not attempted).
    witness : Witness
    method : str
        How ``upper`` was proven (``common quadratic``, ``path-complete, K states``), or why not.
    seconds : float
    names : tuple of str
        The modes' names (for the witness in words).
    """

    system: str
    lower: float
    upper: float | None
    witness: Witness | None
    method: str
    seconds: float
    names: tuple[str, ...] = ()

    @property
    def upper_text(self) -> str:
        """``upper`` in words: the number, or ``not proven``."""
        return "not proven" if self.upper is None else f"{self.upper:.4g}"

    @property
    def verdict(self) -> str:
        if self.upper is not None and self.upper < 0:
            return "certified"
        return "refuted" if self.lower >= 0 else "undecided"


@dataclass(frozen=True)
class AnyOrder:
    """The any-order certificate of one set of gains (module docstring).

    Attributes
    ----------
    bounds : dict of str to Bound
        ``observer``, ``tracking``, ``comparison``.
    states : int
        States of the automaton of admissible signals.
    window : float
        s.
    names : tuple of str
        The modes' names (for the signals in words).
    """

    bounds: dict
    states: int
    window: float
    names: tuple[str, ...] = ()

    @property
    def certified(self) -> bool:
        """(57)'s error systems both decay for every admissible signal."""
        return all(k in self.bounds and self.bounds[k].verdict == "certified" for k in DECISIVE)

    @property
    def refuted(self) -> bool:
        return any(k in self.bounds and self.bounds[k].verdict == "refuted" for k in DECISIVE)

    @property
    def worst(self) -> Witness | None:
        """The worst signal found for (57): the witness of the larger lower bound of its two error systems."""
        found = [self.bounds[k] for k in DECISIVE if k in self.bounds and self.bounds[k].witness]
        return max(found, key=lambda b: b.lower).witness if found else None


def any_order_certificate(graphs: tuple[Graph, ...], schedule, gains: Gains, *, budget: float = BUDGET,
                          systems=("observer", "tracking", "comparison")) -> AnyOrder:
    """Bounds on the worst growth rate of each error system over the schedule's admissible signals.

    Raises
    ------
    TopologyError
        No signal is admissible (no jointly connected block fits in the window), or too many modes.
    """
    try:
        automaton = admissible(graphs, schedule)
    except ValueError as exc:
        raise TopologyError(f"schedule.sequence: {exc}") from None
    if not automaton.states:
        raise TopologyError(f"schedule.window: no signal can be cut into jointly connected blocks of at most "
                            f"{schedule.window:g} s")
    parts = {"observer": observer_parts(gains.L_s), "tracking": controller_parts(gains.K_s),
             "comparison": controller_parts(gains.baseline_K_s)}
    union = union_graph([graphs[m] for m in schedule.sequence])
    components = [c.nodes for c in union.components]
    names = tuple(g.name for g in graphs)
    made = {name: System.of_error(graphs, automaton, components, *parts[name]) for name in systems}
    return AnyOrder(bounds_of(made, parts, budget, names, DECISIVE), len(automaton.states), schedule.window, names)


def bounds_of(systems: dict, parts: dict, budget: float, names: tuple[str, ...], decisive=()) -> dict:
    """The bound of each system (a dict of :class:`System`; ``parts`` their defining matrices: equal parts,
    one computation). The lower bounds come first: once one of the ``decisive`` systems is refuted, so
    are the gains, and the others' upper bounds are not refined."""
    start = time.perf_counter()
    first = {}
    for name, system in systems.items():
        same = [k for k in first if all(np.array_equal(x, y) for x, y in zip(parts[k], parts[name]))]
        first[name] = same[0] if same else name
    lowers = {name: systems[name].lower(start + budget) for name in set(first.values())}
    refuted = [name for name in decisive if name in systems and _rate(lowers[first[name]]) >= 0]
    bounds = {}
    for name in systems:
        if first[name] != name:
            bounds[name] = replace(bounds[first[name]], system=name)
            continue
        why = None if not refuted or name in refuted else \
            f"not refined: the {refuted[0]}'s lower bound refutes the gains"
        bounds[name] = bound(systems[name], name, budget, names=names, witness=lowers[name], refine=why)
    return bounds


def _rate(w: Witness | None) -> float:
    return w.rate if w is not None else -math.inf


class System:
    """One linear switched system on the automaton's signals, as independent diagonal blocks: per block,
    per letter, the generator ``F_ℓ`` (None where no letter is a cell) and the piece map ``E_ℓ``."""

    def __init__(self, automaton: Automaton, pieces: list[tuple[list, list]]):
        self.automaton, self.pieces = automaton, pieces

    @classmethod
    def of_error(cls, graphs, automaton: Automaton, components, A: np.ndarray, G: np.ndarray) -> System:
        """The error system ``ẋ = (I ⊗ A + H_σ ⊗ G) x``, one block per union component (node arrays)."""
        return cls(automaton, [_pieces(graphs, automaton, nodes, A, G) for nodes in components])

    def lower(self, deadline: float) -> Witness | None:
        """The worst periodic admissible signal found before ``deadline`` (module docstring)."""
        return _lower(self.automaton, self.pieces, deadline)

    def upper(self, lower: float, deadline: float, precision: float = PRECISION,
              refine: str | None = None) -> tuple[float | None, str]:
        """The least rate proven (the worst over the blocks), and how; None and why when not attempted
        (``refine``: why only the identity's norm is taken)."""
        upper, methods = -math.inf, []
        for F, E in self.pieces:
            if E[0].shape[0] > DIMENSION_LIMIT:
                return None, (f"not attempted: a block of {E[0].shape[0]} states, more than the {DIMENSION_LIMIT} "
                              "the upper bound takes")
            r, how = _upper(self.automaton, F, E, lower, deadline, precision, refine)
            upper = max(upper, r)
            methods.append(how)
        return upper, methods[0] if len(set(methods)) == 1 else "; ".join(methods)


def bound(system: System, name: str, budget: float = BUDGET, precision: float = PRECISION, *,
          names: tuple[str, ...] = (), witness: Witness | None = None, refine: str | None = None) -> Bound:
    """``[lower, upper]`` of one system over the automaton's signals: the worst over its blocks
    (``names``: the modes', for the witness in words; ``witness``: the lower bound's, when already
    found; ``refine``: why the upper bound is left at the identity's)."""
    start = time.perf_counter()
    deadline = start + budget
    witness = witness or system.lower(deadline)
    lower = _rate(witness)
    upper, how = system.upper(lower, deadline, precision, refine)
    return Bound(name, lower, upper, witness, how, time.perf_counter() - start, names)


def _pieces(graphs, automaton: Automaton, nodes: np.ndarray, A: np.ndarray, G: np.ndarray):
    """Per letter, the generator ``F_σ`` and the piece map ``expm(F_σ τ)`` on the component ``nodes``."""
    F = {m: error_operator(blocks(graphs[m], nodes[None])[0], A, G) for m in {ℓ.mode for ℓ in automaton.letters}}
    return ([F[ℓ.mode] for ℓ in automaton.letters], [expm(F[ℓ.mode] * ℓ.dwell) for ℓ in automaton.letters])


def _lower(automaton: Automaton, pieces, deadline: float) -> Witness | None:
    """The periodic admissible signal of the largest rate among the cycles tried (module docstring)."""
    best = None
    for word in automaton.cycles(CYCLE_PIECES, CYCLE_LIMIT):  # a repetition may be the only cycle of its cuts
        best = _better(best, _witness(automaton, pieces, word))
        if time.perf_counter() > deadline:
            return best
    for w in _beam(automaton, pieces, deadline):
        best = _better(best, w)
    return best


def _witness(automaton: Automaton, pieces, word: tuple[int, ...]) -> Witness:
    """The periodic signal ``word`` repeated, with the spectral radius of its one-period product."""
    rho = 0.0
    for _, E in pieces:
        Phi = E[word[0]]
        for k in word[1:]:
            Phi = E[k] @ Phi
        rho = max(rho, float(np.max(np.abs(np.linalg.eigvals(Phi)))))
    period = sum(automaton.letters[k].dwell for k in word)
    return Witness(tuple((automaton.letters[k].mode, automaton.letters[k].dwell) for k in word), rho, period)


def _better(best: Witness | None, w: Witness) -> Witness:
    """The faster-growing signal; on a tie (a repetition of a signal, in rounding) the one found first, the shorter."""
    return w if best is None or w.rate > best.rate + TIE * max(1.0, abs(best.rate)) else best


def _beam(automaton: Automaton, pieces, deadline: float):
    """Longer cycles than the enumeration reaches: from each block start, the ``BEAM`` paths of largest
    growth ``ln ‖Φ‖_F / t`` are extended piece by piece, up to ``BEAM_PIECES``; every kept path back at
    its start is a periodic admissible signal, yielded as a :class:`Witness` (ρ of the kept product)."""
    for s in automaton.starts:
        if automaton.states[s][2] is None:
            continue
        beam = [(s, (), [np.eye(E[0].shape[0]) for _, E in pieces], 0.0, 0.0)]
        for _ in range(BEAM_PIECES):
            grown = []
            for q, word, Phis, logs, elapsed in beam:
                for letter, q2 in automaton.outgoing[q]:
                    Phi2 = [E[letter] @ Phi for Phi, (_, E) in zip(Phis, pieces)]
                    scale = max(float(np.linalg.norm(P)) for P in Phi2) or 1.0
                    grown.append((q2, word + (letter,), [P / scale for P in Phi2], logs + math.log(scale),
                                  elapsed + automaton.letters[letter].dwell))
            beam = sorted(grown, key=lambda b: b[3] / b[4], reverse=True)[:BEAM]
            for q, word, Phis, logs, elapsed in beam:
                if q == s:
                    rho = max(float(np.abs(np.linalg.eigvals(P)).max()) for P in Phis) * math.exp(logs)
                    yield Witness(tuple((automaton.letters[k].mode, automaton.letters[k].dwell) for k in word),
                                  rho, elapsed)
            if time.perf_counter() > deadline:
                return


def proven_rate(automaton: Automaton, F, E, P) -> float:
    """The growth rate (1/s) the matrices ``P`` (one per state, or one for all) prove, in NumPy.

    Per transition ``q —ℓ→ q'``: ``r_t = ln λ_max(C_q⁻¹ E_ℓᵀ P_q' E_ℓ C_q⁻ᵀ) / (2 τ_ℓ)`` with
    ``P_q = C_q C_qᵀ`` (an allowance of ``ROUNDING · n ε κ(P_q)`` on the eigenvalue), and over a cell of
    width w the larger of ``r_t`` and ``(r_t τ + μ w)/(τ + w)``, μ the logarithmic norm of ``F_σ`` in
    ``P_q'``. The largest over the transitions; ``inf`` when some ``P_q`` is not positive definite.
    """
    P = [P] * len(automaton.states) if isinstance(P, np.ndarray) else list(P)
    n = P[0].shape[0]
    try:
        C = [np.linalg.cholesky((Pq + Pq.T) / 2) for Pq in P]
    except np.linalg.LinAlgError:
        return math.inf
    Ci = [np.linalg.inv(c) for c in C]
    kappa = [np.linalg.cond(Pq) for Pq in P]
    worst = -math.inf
    for q, k, q2 in automaton.transitions:
        letter = automaton.letters[k]
        M = Ci[q] @ E[k].T @ P[q2] @ E[k] @ Ci[q].T
        lam = float(np.linalg.eigvalsh((M + M.T) / 2)[-1])
        lam += ROUNDING * n * np.finfo(float).eps * kappa[q] * float(np.abs(M).max())
        if lam <= 0:
            continue
        r = math.log(lam) / (2 * letter.dwell)
        if letter.width:
            S = C[q2].T @ F[k] @ Ci[q2].T
            mu = float(np.linalg.eigvalsh((S + S.T) / 2)[-1])
            r = max(r, (r * letter.dwell + mu * letter.width) / (letter.dwell + letter.width))
        worst = max(worst, r)
    return worst


def _upper(automaton: Automaton, F, E, lower: float, deadline: float, precision: float, refine: str | None = None):
    """``(rate, how)``: the least rate proven within ``precision`` of ``lower`` — by one common quadratic
    function when every piece alone contracts (then it may suffice), then by one per state; each by the
    LMIs where they are small enough (:data:`LMI_VARIABLES`), then, while the gap stays, by descent
    (:func:`_descend`; per state from the common function's factor)."""
    n = E[0].shape[0]
    best, how = proven_rate(automaton, F, E, np.eye(n)), "P = I only (no better Lyapunov function found)"
    if lower >= 0 or refine:
        return best, f"P = I only, loose ({refine or 'not refined: the lower bound refutes'})"
    alone = all(np.abs(np.linalg.eigvals(e)).max() < 1 for e in E)
    start = None  # the common function's factor, where one was found: where the descent per state starts
    for states in ((1,) if alone else ()) + (len(automaton.states),):
        name = "common quadratic" if states == 1 else f"path-complete, {states} states"
        if states * n * (n + 1) // 2 <= LMI_VARIABLES and best - lower >= precision:  # quick and tight
            found = _search(automaton, F, E, states, lower, best, deadline, precision)
            if found is not None and found < best:
                best, how = found, name
        if best - lower < precision or time.perf_counter() > deadline:
            break
        found, factor = _descend(automaton, F, E, states, lower + precision, deadline, start)
        if found < best:
            best, how = found, name
        start = factor
    return best, how


def _descend(automaton: Automaton, F, E, states: int, target: float, deadline: float,
             start: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """The rate proven by Lyapunov matrices ``P_j = C_j C_jᵀ`` found by descent on their Cholesky factors.

    The rate of a transition ``q —ℓ→ q'`` is ``ln σ_max(C_q'ᵀ E_ℓ C_q⁻ᵀ) / τ_ℓ``; L-BFGS minimises a
    smooth maximum over the transitions, ``(1/β) ln Σ e^{β r_t}``, for β rising through ``SHARPNESS``,
    from ``start`` (one factor for every state) or the identity slightly perturbed (a fixed seed: σ_max
    is not differentiable where singular values tie, as they do at the identity), until the smooth
    maximum (never below the largest rate) reaches ``target`` or the ``deadline`` passes. Each stage's
    matrices are judged by :func:`proven_rate` alone, so the method needs no optimality: it scales where
    the LMIs do not (transitions × n³ per step, against an interior point's (states n²)³). Returns the
    least rate proven and its factor.
    """
    from scipy.linalg import solve_triangular
    from scipy.optimize import minimize

    n = E[0].shape[0]
    t = np.array(automaton.transitions) if states > 1 else np.array([(0, k, 0) for k in range(len(E))])
    Et = np.stack([E[k] for k in t[:, 1]])
    tau = np.array([automaton.letters[k].dwell for k in t[:, 1]])
    low = np.tril_indices(n)

    def factors(x):
        C = np.zeros((states, n, n))
        C[:, low[0], low[1]] = x.reshape(states, -1)
        return C

    def objective(x, beta):
        C = factors(x)
        X = np.stack([solve_triangular(c, np.eye(n), lower=True).T for c in C])  # C⁻ᵀ
        M = np.swapaxes(C[t[:, 2]], 1, 2) @ Et @ X[t[:, 0]]
        U, s, Vt = np.linalg.svd(M)
        u, sigma, v = U[:, :, 0], s[:, 0], Vt[:, 0, :]
        r = np.log(sigma) / tau
        top = r.max()
        p = np.exp(beta * (r - top))
        f = reached[0] = top + np.log(p.sum()) / beta
        coef = p / p.sum() / (tau * sigma)
        Xv = np.einsum("tij,tj->ti", X[t[:, 0]], v)
        G = np.zeros_like(C)
        np.add.at(G, t[:, 2], coef[:, None, None] * np.einsum("tij,tj->ti", Et, Xv)[:, :, None] * u[:, None, :])
        np.add.at(G, t[:, 0], -(coef * sigma)[:, None, None] * Xv[:, :, None] * v[:, None, :])
        return f, G[:, low[0], low[1]].ravel()

    reached = [math.inf]

    def stop(_):
        if reached[0] <= target or time.perf_counter() > deadline:
            raise StopIteration

    x = np.tile((np.eye(n) if start is None else start)[low], states)
    x = x + START_NOISE * np.random.default_rng(0).standard_normal(x.size)
    best, factor = math.inf, None
    for beta in SHARPNESS:
        if time.perf_counter() > deadline:
            break
        with np.errstate(all="ignore"):
            x = minimize(objective, x, args=(beta,), jac=True, method="L-BFGS-B", callback=stop,
                         options={"maxiter": DESCENT_STEPS}).x
        C = factors(x)
        rate = proven_rate(automaton, F, E, [c @ c.T for c in C] if states > 1 else C[0] @ C[0].T)
        if rate < best:
            best, factor = rate, C[0]
        if best <= target:
            break
    return best, factor


def _search(automaton: Automaton, F, E, states: int, lower: float, hi: float, deadline: float,
            precision: float) -> float | None:
    """The least proven rate found with ``states`` Lyapunov matrices: r tried just above ``lower`` first
    (path-complete functions are often that tight), then steps doubling up to ``hi`` until the LMIs
    hold, then bisection down; at most ``SOLVES`` solves, each candidate checked by :func:`proven_rate`."""
    problem, best, lo, step = _Lmi(automaton, E, states), None, lower, precision
    r = lower + precision / 2
    for _ in range(SOLVES):
        if time.perf_counter() > deadline or r >= hi:
            break
        P = problem.solve(r)
        rate = math.inf if P is None else proven_rate(automaton, F, E, P if states > 1 else P[0])
        if rate <= r + precision / 4:  # the LMIs held, up to the solver's accuracy
            best = rate if best is None else min(best, rate)
            if best - lo < precision:
                break
            hi, r = best, (lo + best) / 2
        else:
            lo, step = r, 2 * step
            r = (lo + hi) / 2 if best is not None else lower + step
    return best


class _Lmi:
    """The Lyapunov LMIs ``β_ℓ E_ℓᵀ P_q' E_ℓ − P_q ⪯ 0``, ``P_q ⪰ I``, minimise ``Σ tr P_q``, with
    ``β = e^{−2 r τ}`` a parameter per distinct dwell: compiled once for every r of the bisection."""

    def __init__(self, automaton: Automaton, E, states: int):
        import cvxpy as cp

        n = E[0].shape[0]
        self.P = [cp.Variable((n, n), symmetric=True) for _ in range(states)]
        dwells = sorted({ℓ.dwell for ℓ in automaton.letters})
        self.beta = {d: cp.Parameter(nonneg=True) for d in dwells}
        at = (lambda q: self.P[q]) if states > 1 else (lambda q: self.P[0])
        eye = np.eye(n)
        cons = [P >> eye for P in self.P]
        pairs = automaton.transitions if states > 1 else {(0, k, 0) for k in range(len(automaton.letters))}
        for q, k, q2 in pairs:
            ET = E[k].T
            cons.append(self.beta[automaton.letters[k].dwell] * (ET @ at(q2) @ E[k]) - at(q) << 0)
        self.problem = cp.Problem(cp.Minimize(sum(cp.trace(P) for P in self.P) / (n * states)), cons)

    def solve(self, r: float):
        import cvxpy as cp

        for d, beta in self.beta.items():
            beta.value = math.exp(-2 * r * d)
        try:
            with warnings.catch_warnings():  # an inaccurate solution is judged by proven_rate, not by cvxpy
                warnings.simplefilter("ignore")
                self.problem.solve(solver=cp.CLARABEL, tol_gap_abs=SOLVER_TOL, tol_gap_rel=SOLVER_TOL,
                                   tol_feas=SOLVER_TOL)
        except cp.error.SolverError:
            return None
        if self.problem.status not in ("optimal", "optimal_inaccurate"):
            return None
        return [P.value for P in self.P]
