"""Switching leader-following modes checked by brute force, written from the problem statement, not from uuvsynth.

A mode is an undirected graph on followers ``0..n-1`` (edges of weight 1) with a set of pinned followers;
its structure matrix is ``H = L + B``. A set of modes is jointly connected when every component of the union
graph holds a pinned follower. A periodic word ``((σ_0, τ_0), ..., (σ_{p-1}, τ_{p-1}))`` repeated forever is
admissible for window ``T`` when consecutive pieces (the wrap included) change mode and obey ``follows``, and
the signal can be cut, from time 0 on, into blocks of dwell ≤ T (relative tolerance 1e-9) each jointly
connected: in the graph on cut positions ``0..p-1`` node 0 reaches a cycle. The error in mode ``m`` obeys
``x' = (kron(I, A) + kron(H_m, G)) x``; a word's growth rate is ``ln ρ(period map) / Σ τ``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.linalg import expm

RTOL = 1e-9


def structure(n, edges, pins) -> np.ndarray:
    """The structure matrix ``H = L + diag(b)`` of ``n`` followers, undirected unit ``edges`` and ``pins``."""
    H = np.zeros((n, n))
    for i, j in edges:
        if i != j:
            H[i, j] -= 1.0
            H[j, i] -= 1.0
            H[i, i] += 1.0
            H[j, j] += 1.0
    for i in set(pins):
        H[i, i] += 1.0
    return H


def jointly_connected(n, modes, chosen) -> bool:
    """Whether every follower is reachable from the leader in the union of the modes ``chosen`` (indices).

    ``modes`` is a list of ``(edges, pins)``. The leader reaches the pinned followers, then spreads along edges.
    """
    adj = [set() for _ in range(n)]
    reached = set()
    for m in set(chosen):
        edges, pins = modes[m]
        for i, j in edges:
            adj[i].add(j)
            adj[j].add(i)
        reached.update(pins)
    todo = list(reached)
    while todo:
        for k in adj[todo.pop()] - reached:
            reached.add(k)
            todo.append(k)
    return len(reached) == n


def _may_follow(prev, nxt, follows) -> bool:
    """A switch from mode ``prev`` to ``nxt``: it must change the mode, and ``nxt`` be in ``follows[prev]``.

    A mode missing from a given ``follows`` map has no allowed successor.
    """
    return nxt != prev and (follows is None or nxt in follows.get(prev, ()))


def periodic_admissible(n, modes, word, window, follows=None) -> bool:
    """Whether the word ``((mode, dwell), ...)`` repeated forever is admissible for the window ``window``.

    Every consecutive pair of pieces, the wrap from the last to the first included, must pass the switch rule
    (so a one-piece word never is admissible). Edge ``i -> (i + L) mod p`` for every block of ``L >= 1`` pieces
    from position ``i`` (wrapping, possibly over more than one period) with dwell ≤ window (1 + 1e-9) that is
    jointly connected; admissible iff node 0 reaches a cycle. Dwells must be positive.
    """
    p = len(word)
    if p == 0:
        return False
    sigma = [m for m, _ in word]
    tau = [float(t) for _, t in word]
    if min(tau) <= 0:
        raise ValueError("dwells must be positive")
    if not all(_may_follow(sigma[k], sigma[(k + 1) % p], follows) for k in range(p)):
        return False
    limit = window * (1 + RTOL)
    succ = []
    for i in range(p):
        out, total, length = set(), 0.0, 0
        while True:
            total += tau[(i + length) % p]
            length += 1
            if total > limit:
                break
            if jointly_connected(n, modes, (sigma[(i + k) % p] for k in range(length))):
                out.add((i + length) % p)
        succ.append(out)
    # Nodes reachable from 0; then prune nodes without successors until stable: a cycle is reachable iff any remain.
    seen, todo = {0}, [0]
    while todo:
        for j in succ[todo.pop()] - seen:
            seen.add(j)
            todo.append(j)
    alive = set(seen)
    changed = True
    while changed:
        dead = {i for i in alive if not succ[i] & alive}
        alive -= dead
        changed = bool(dead)
    return bool(alive)


def _is_repetition(word) -> bool:
    """Whether ``word`` is a shorter word repeated more than once."""
    p = len(word)
    return any(p % d == 0 and list(word) == list(word[:d]) * (p // d) for d in range(1, p))


def periodic_words(n, modes, dwells, window, max_pieces, follows=None):
    """Every admissible periodic word of 1..max_pieces pieces with dwells from ``dwells``, as tuples of pieces.

    Brute force over ``itertools.product`` of (mode, dwell) pieces, shortest first, in product order; words that
    are a shorter word repeated are skipped; rotations are kept (admissibility starts at the cut before piece 0).
    """
    pieces = list(itertools.product(range(len(modes)), dwells))
    words = []
    for p in range(1, max_pieces + 1):
        for word in itertools.product(pieces, repeat=p):
            if not _is_repetition(word) and periodic_admissible(n, modes, word, window, follows):
                words.append(word)
    return words


def period_rate(n, modes, A, G, word) -> float:
    """``ln ρ(expm(F_{σ_{p-1}} τ_{p-1}) ... expm(F_{σ_0} τ_0)) / Σ τ`` with ``F_m = kron(I, A) + kron(H_m, G)``."""
    A, G = np.asarray(A, float), np.asarray(G, float)
    M = np.eye(n * A.shape[0])
    for m, tau in word:
        F = np.kron(np.eye(n), A) + np.kron(structure(n, *modes[m]), G)
        M = expm(F * tau) @ M
    rho = max(abs(np.linalg.eigvals(M)))
    return math.log(rho) / sum(t for _, t in word) if rho > 0 else -math.inf


def worst_periodic_rate(n, modes, A, G, dwells, window, max_pieces, follows=None):
    """The largest growth rate over ``periodic_words`` and the first word attaining it; ``(-inf, None)`` if none."""
    best, arg = -math.inf, None
    for word in periodic_words(n, modes, dwells, window, max_pieces, follows):
        rate = period_rate(n, modes, A, G, word)
        if arg is None or rate > best:
            best, arg = rate, word
    return best, arg
