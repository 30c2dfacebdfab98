"""graph — the switching signals ``order: any`` admits, as a finite automaton (SPEC A7.6, Assumption 3).

A signal is a sequence of *pieces* ``(σ_k, τ_k)``: mode σ_k held for τ_k seconds, τ_k a declared
dwell, σ_{k+1} one of the modes that may follow σ_k (by default any other mode in play: a switch
changes the mode). It is **admissible** when it can be cut, at switching instants, into consecutive
*blocks* each no longer than the window T and jointly connected: the union of the block's graphs
reaches every follower from the leader.

The automaton reads pieces. A state is ``(used, elapsed, last)``: what the current block's modes
make of the graph (whether their union is connected, and otherwise which future sets of modes
would complete it), the block's length so far and the last mode. Reading ``(σ, τ)`` with
``elapsed + τ ≤ T`` goes on to ``(used ∪ σ, elapsed + τ, σ)`` and, when the union is connected, may
also cut: ``(∅, 0, σ)``, a new block. With dwells given as values, a signal is admissible iff the
automaton has an infinite run on it: every piece is at least the shortest dwell long, so an
infinite run cuts infinitely often. States on no infinite run are removed (no admissible signal
passes them); when none is left, no signal is admissible. The automaton is nondeterministic on
purpose: cutting at the first connected instant is not always possible (the rest of the signal may
then need a block longer than T).

Dwells given as an interval ``[min, max]`` are read as ``CELLS`` cells ``[d_j, d_{j+1}]`` plus the
point ``max``: a cell's piece counts its left end towards the block's length — every admissible
signal is then accepted (a piece of a cell is at least its left end long), with some whose blocks
are longer than T by less than a cell's width per piece (the set is over-approximated: a bound over
it holds for the admissible set), and a signal built from the cells' left ends and ``max`` is
admissible exactly. The certificate (:mod:`uuvsynth.certificate.anyorder`) covers every dwell inside
each cell; its counterexamples use those points.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from .topology import Graph, union_graph

CELLS = 4  # cells of a dwell interval
MAX_MODES = 12  # modes in play whose connectivity of every subset is tabulated (2^12)
TIME_TOL = 1e-9  # relative: a block exactly as long as the window fits
PATHS = 100  # paths the cycle enumeration may explore per cycle it may return


@dataclass(frozen=True)
class Letter:
    """A piece the automaton reads: ``mode`` held for ``dwell`` s — or for any time in
    ``[dwell, dwell + width]`` (a cell of a dwell interval)."""

    mode: int
    dwell: float
    width: float = 0.0


@dataclass(frozen=True)
class Automaton:
    """The admissible signals of a schedule (module docstring).

    Attributes
    ----------
    letters : tuple of Letter
    states : tuple of (int, float, int or None)
        ``(used, elapsed, last)``: ``used`` a class of the current block's modes (0: no mode yet), by
        the sets of modes that would complete them; ``elapsed`` s; ``last`` the last mode (None at the
        start).
    transitions : tuple of (int, int, int)
        ``(state, letter, state)`` indices.
    starts : tuple of int
        The states that begin a block: ``(0, 0.0, last)``.
    """

    letters: tuple[Letter, ...]
    states: tuple[tuple[int, float, int | None], ...]
    transitions: tuple[tuple[int, int, int], ...]
    starts: tuple[int, ...]

    @cached_property
    def outgoing(self) -> dict[int, list[tuple[int, int]]]:
        out: dict[int, list[tuple[int, int]]] = {q: [] for q in range(len(self.states))}
        for q, letter, q2 in self.transitions:
            out[q].append((letter, q2))
        return out

    @lru_cache(maxsize=8)  # noqa: B019 — a design search bounds many gains on one automaton
    def cycles(self, length: int, limit: int) -> tuple[tuple[int, ...], ...]:
        """Periodic admissible signals: paths of at most ``length`` pieces from a block's start back to
        it, as tuples of letter indices, each periodic signal once (one rotation), shortest first, at
        most ``limit`` of them, after at most ``PATHS × limit`` paths explored (the shorter ones
        first: a wide automaton stops at shorter cycles)."""
        seen: dict[tuple[int, ...], tuple[int, ...]] = {}
        budget = PATHS * limit
        for depth in range(1, length + 1):
            for s in self.starts:
                if self.states[s][2] is None:
                    continue  # the signal's first state: never re-entered
                stack = [(s, ())]
                while stack:
                    q, word = stack.pop()
                    budget -= len(self.outgoing[q])
                    if budget < 0:
                        return tuple(seen.values())
                    for letter, q2 in self.outgoing[q]:
                        w = word + (letter,)
                        if len(w) < depth:
                            stack.append((q2, w))
                        elif q2 == s and (key := min(w[k:] + w[:k] for k in range(depth))) not in seen:
                            seen[key] = w
                            if len(seen) >= limit:
                                return tuple(seen.values())
        return tuple(seen.values())


def walk(automaton: Automaton, rng: np.random.Generator):
    """A random admissible signal: from the signal's start, each next piece drawn uniformly among the
    automaton's transitions (so every block is cut within the window); yields ``(mode, dwell)``, the
    dwell a cell's left end (exactly admissible)."""
    q = next(s for s in automaton.starts if automaton.states[s][2] is None)
    while True:
        options = automaton.outgoing[q]
        letter, q = options[int(rng.integers(len(options)))]
        yield automaton.letters[letter].mode, automaton.letters[letter].dwell


def connectivity(graphs: tuple[Graph, ...], modes: tuple[int, ...]) -> np.ndarray:
    """Whether the union of each subset of ``modes`` reaches every follower: a boolean per bitmask."""
    if len(modes) > MAX_MODES:
        raise ValueError(f"order: any handles up to {MAX_MODES} modes in play")
    out = np.zeros(1 << len(modes), dtype=bool)
    for mask in range(1, out.size):
        chosen = [graphs[m] for k, m in enumerate(modes) if mask >> k & 1]
        out[mask] = union_graph(chosen).unreachable.size == 0
    return out


def dwell_letters(schedule) -> tuple[tuple[float, float], ...]:
    """``(dwell, width)`` of the pieces a mode may be held for: each value, or the cells of an interval."""
    if not schedule.dwell_range:
        return tuple((d, 0.0) for d in schedule.dwell)
    lo, hi = schedule.dwell
    if hi == lo:
        return ((lo, 0.0),)
    edges = np.linspace(lo, hi, CELLS + 1)
    return tuple((float(a), float(b - a)) for a, b in zip(edges[:-1], edges[1:])) + ((float(hi), 0.0),)


def admissible(graphs: tuple[Graph, ...], schedule) -> Automaton:
    """The trimmed automaton of the schedule's admissible signals (module docstring).

    Raises
    ------
    ValueError
        More than ``MAX_MODES`` modes in play.
    """
    modes = schedule.sequence
    bit = {m: 1 << k for k, m in enumerate(modes)}
    conn = connectivity(graphs, modes)
    # a block's modes matter only through the sets of modes that would complete them
    signature = {mask: tuple(np.flatnonzero(conn[mask | np.arange(conn.size)]).tolist()) for mask in range(conn.size)}
    classes: dict[tuple, int] = {}
    for mask in range(conn.size):
        classes.setdefault(signature[mask], mask)
    letters = tuple(Letter(m, d, w) for m in modes for d, w in dwell_letters(schedule))
    window = schedule.window * (1 + TIME_TOL)

    states: dict[tuple, int] = {}
    transitions: list[tuple[int, int, int]] = []

    def state(key) -> int:
        if key not in states:
            states[key] = len(states)
            frontier.append(key)
        return states[key]

    frontier: list[tuple] = []
    start = state((0, 0.0, None))
    while frontier:
        used, elapsed, last = key = frontier.pop()
        q = states[key]
        for k, letter in enumerate(letters):
            if letter.mode not in schedule.successors(last) or elapsed + letter.dwell > window:
                continue
            mask = classes[signature[used | bit[letter.mode]]]
            transitions.append((q, k, state((mask, round(elapsed + letter.dwell, 12), letter.mode))))
            if conn[mask]:
                transitions.append((q, k, state((0, 0.0, letter.mode))))
    return _trimmed(letters, list(states), transitions, start)


def _trimmed(letters, keys, transitions, start) -> Automaton:
    """Only the states on some infinite run: the greatest set of states each with a transition into
    it (a run can go on from each), then those of it the start reaches."""
    alive = set(range(len(keys)))
    while True:
        gone = alive - {q for q, _, q2 in transitions if q in alive and q2 in alive}
        if not gone:
            break
        alive -= gone
    kept = [(q, k, q2) for q, k, q2 in transitions if q in alive and q2 in alive]
    out: dict[int, list[int]] = {}
    for q, _, q2 in kept:
        out.setdefault(q, []).append(q2)
    reach, stack = {start} & alive, [start] if start in alive else []
    while stack:
        for b in out.get(stack.pop(), ()):
            if b not in reach:
                reach.add(b)
                stack.append(b)
    order = sorted(reach)
    index = {q: i for i, q in enumerate(order)}
    kept = tuple((index[a], k, index[b]) for a, k, b in kept if a in index and b in index)
    starts = tuple(index[q] for q in order if keys[q][0] == 0 and keys[q][1] == 0.0)
    return Automaton(letters, tuple(keys[q] for q in order), kept, starts)
