"""study — what breaks deployed gains: every single (and double) link, pin and vehicle loss.

For each failure — one edge of one mode lost, one pin of one mode lost, or one vehicle gone with
its links from every mode — the failed topology is re-certified from the numbers: λ₀ after the
loss, whether the leader still reaches every follower (unreachable followers named), whether the
gains still certify, and the achieved decay rates or monodromy radii. Failures are ranked from most
to least severe: assumption broken, then not certified, then by the least margin
``min(decay_obs − α_o, decay_ctl − α_c, −ln ρ / period)`` (1/s).

Small fleets and switching sets are re-certified exactly (:func:`uuvsynth.certificate.recertify.certify_gains`
on the failed topologies, batched). A large fixed fleet takes the fast route: the smallest
eigenvalue after a link or pin loss solves the rank-one secular equation of ``H − w v vᵀ`` (one
eigendecomposition of H for all of them); vehicle losses are batched eigenvalue problems; the
leader's reach comes from the graph; and since a loss only lowers eigenvalues (interlacing), the
exact interval test on ``[λ_min after, λ_max before]`` proves a failure harmless. A failure the
interval test does not prove is re-certified exactly, so every verdict is exact.

Two readings. :func:`what_if` asks "are *these* gains N-1 secure?": one set of gains against every
failure. :func:`what_if_redesign` asks "is this topology N-1 securable if we redesign after a
failure?": for every failure the whole design pipeline on the degraded topology (analysis, LMIs
with the file's design settings, certificate), one LMI solve per distinct λ₀ — a design depends on
the topology only through λ₀, and the compiled cvxpy problem is re-used across λ₀ (DPP).

The failures and their results, shared by both readings, are in :mod:`uuvsynth.study.failures`;
the redesign reading in :mod:`uuvsynth.study.redesign`. Both are importable from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..certificate.recertify import Deployed
from ..graph.topology import topology_graphs
from ..io.config import Topology
from ..lmi.channel import decays_at_least, interval_decay
from .failures import (
    Failure,
    FailureResult,
    FailureVerdict,
    check_size,
    failures_of,
    pair_cases,
    ranked,
    recertified_failures,
    without,
)
from .redesign import SAME_LAMBDA0, Redesign, what_if_redesign

# Importable from here: the API of both readings, wherever each piece is defined.
__all__ = ["EVERY_FAILURE_LIMIT", "SAME_LAMBDA0", "Failure", "FailureResult", "Redesign", "WhatIf", "failures_of",
           "what_if", "what_if_redesign", "without"]

EVERY_FAILURE_LIMIT = 64  # followers: up to this many (or with a schedule) every failure is re-certified exactly


@dataclass(frozen=True)
class WhatIf(FailureVerdict):
    """Every single failure (and with ``pairs`` every double one) of a topology, ranked, for given
    gains: ``exit_code`` is 0 when every single failure keeps the certificate (N-1 secure), else 1."""

    topology: Topology
    deployed: Deployed
    singles: tuple[FailureResult, ...]
    pairs: tuple[FailureResult, ...] | None
    pairs_total: int  # double failures there are (``pairs`` holds a seeded sample when fewer)
    reading = "gains"


def _secular_min(lam: np.ndarray, z: np.ndarray, w: np.ndarray, iterations: int = 80) -> np.ndarray:
    """Smallest eigenvalue of ``H − w v vᵀ`` for each row: ``1 − w Σ_k z_k² / (λ_k − μ) = 0``, with
    ``z = Uᵀ v``; the root lies in ``[λ_1 − w‖v‖², λ_1]``, where the left side decreases in μ."""
    lo = lam[0] - w * np.sum(z * z, axis=1)
    hi = np.full(w.shape, lam[0])
    for _ in range(iterations):
        mid = (lo + hi) / 2
        gap = lam[None, :] - mid[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            f = 1 - w * np.sum(np.where(z != 0, z * z / gap, 0.0), axis=1)
        lo, hi = np.where(f > 0, mid, lo), np.where(f > 0, hi, mid)
    return lo


class _Cuts:
    """Which followers a single loss cuts off from the leader, for every loss at once.

    One depth-first search (Tarjan) gives each node's discovery time, low point and subtree: a link
    loss separates something only if the link is a bridge, a vehicle loss only if the vehicle is an
    articulation point, and the separated parts are subtrees; prefix sums of the pins over the
    discovery order tell whether a part still holds a pinned follower. Exact, O(N + E).
    """

    def __init__(self, n: int, i: np.ndarray, j: np.ndarray, b: np.ndarray):
        nbrs = [[] for _ in range(n)]
        for a, c in zip(i.tolist(), j.tolist()):
            nbrs[a].append(c)
            nbrs[c].append(a)
        tin, low, parent = [-1] * n, [0] * n, [-1] * n
        self.order, self.size, self.comp = [], [1] * n, [0] * n
        self.children: list[list[int]] = [[] for _ in range(n)]
        t = 0
        for root in range(n):
            if tin[root] >= 0:
                continue
            stack = [(root, iter(nbrs[root]))]
            tin[root] = low[root] = t
            t += 1
            self.order.append(root)
            self.comp[root] = root
            while stack:
                v, it = stack[-1]
                for w in it:
                    if tin[w] < 0:
                        parent[w], tin[w], low[w] = v, t, t
                        t += 1
                        self.order.append(w)
                        self.comp[w] = root
                        self.children[v].append(w)
                        stack.append((w, iter(nbrs[w])))
                        break
                    if w != parent[v]:
                        low[v] = min(low[v], tin[w])
                else:
                    stack.pop()
                    if parent[v] >= 0:
                        p = parent[v]
                        low[p] = min(low[p], low[v])
                        self.size[p] += self.size[v]
        self.tin, self.low, self.parent = tin, low, parent
        pinned = np.asarray(b)[self.order] > 0
        self.pins = np.r_[0, np.cumsum(pinned)]  # pins among the first k nodes in discovery order
        self.pin_weight = np.asarray(b)

    def _subtree(self, v: int) -> list[int]:
        return self.order[self.tin[v]:self.tin[v] + self.size[v]]

    def _pins(self, nodes_range: tuple[int, int]) -> int:
        return int(self.pins[nodes_range[1]] - self.pins[nodes_range[0]])

    def _parts(self, cut: list[int], comp_root: int, removed: set[int]) -> list[int]:
        """Nodes of the component of ``comp_root`` that lose the leader when the subtrees rooted at
        ``cut`` separate from the rest (``removed`` nodes are gone)."""
        lost = []
        rest = set(self._subtree(comp_root)) - removed
        for v in cut:
            sub = self._subtree(v)
            rest -= set(sub)
            if self._pins((self.tin[v], self.tin[v] + self.size[v])) == 0:
                lost += sub
        if not any(self.pin_weight[k] > 0 for k in rest):
            lost += sorted(rest)
        return sorted(lost)

    def unreached(self, f: Failure, names: dict[str, int], edges: dict) -> list[int]:
        if f.kind == "link":
            a, c, _ = edges[frozenset(f.nodes)]
            v = c if self.parent[c] == a else a if self.parent[a] == c else None
            if v is None or self.low[v] <= self.tin[self.parent[v]]:
                return []  # not a bridge: the component stays connected
            return self._parts([v], self.comp[v], set())
        k = names[f.nodes[0]]
        root = self.comp[k]
        if f.kind == "pin":
            others = any(self.pin_weight[x] > 0 for x in self._subtree(root) if x != k)
            return [] if others else self._subtree(root)
        # a vehicle: its children whose low point does not climb above it fall off (all of them at a root)
        cut = [w for w in self.children[k] if self.parent[k] < 0 or self.low[w] >= self.tin[k]]
        lost = self._parts(cut, root, {k})
        return [x for x in lost if x != k]


def _fast(top: Topology, deployed: Deployed, singles: list[Failure]) -> list[FailureResult]:
    """Single failures of a large fixed topology (see the module docstring)."""
    graph = topology_graphs(top)[0]
    H = graph.dense_H()
    A = graph.adjacency if graph.dense else graph.adjacency.toarray()
    lam, U = np.linalg.eigh(H)
    names = {name: k for k, name in enumerate(top.followers)}
    lam_max = float(lam[-1])
    edges = {frozenset((top.followers[i], top.followers[j])): (i, j, w) for i, j, w in top.modes[0].edges}
    lam_min = np.empty(len(singles))
    vehicles = [k for k, f in enumerate(singles) if f.kind == "vehicle"]
    rank_one = [k for k, f in enumerate(singles) if f.kind != "vehicle"]
    if rank_one:
        z, w = [], []
        for k in rank_one:
            f = singles[k]
            if f.kind == "link":
                i, j, weight = edges[frozenset(f.nodes)]
                z.append(U[i] - U[j])
            else:
                i = names[f.nodes[0]]
                weight = graph.b[i]
                z.append(U[i])
            w.append(weight)
        lam_min[rank_one] = _secular_min(lam, np.array(z), np.array(w))
    if vehicles:
        idx = [names[singles[k].nodes[0]] for k in vehicles]
        reduced = []
        for i in idx:
            keep = np.r_[0:i, i + 1:graph.n]
            Hv = H[np.ix_(keep, keep)].copy()
            Hv[np.arange(keep.size), np.arange(keep.size)] -= A[keep, i]  # its links are gone
            reduced.append(Hv)
        lam_min[vehicles] = np.linalg.eigvalsh(np.array(reduced))[:, 0]
    cuts = _Cuts(graph.n, graph.i, graph.j, graph.b)
    reach = [tuple(top.followers[k] for k in cuts.unreached(f, names, edges)) for f in singles]
    g = deployed.gains
    obs_ok = decays_at_least(g.L_s, g.K_s, deployed.alpha_o, lam_min, lam_max)[0]
    ctl_ok = decays_at_least(g.L_s, g.K_s, deployed.alpha_c, lam_min, lam_max)[1]
    proven = obs_ok & ctl_ok & np.array([not r for r in reach])
    d_obs, d_ctl = interval_decay(g.L_s, g.K_s, lam_min, lam_max)
    out: list[FailureResult | None] = [None] * len(singles)
    redo = [k for k in range(len(singles)) if not proven[k]]
    for k, result in zip(redo, recertified_failures(top, deployed, [(singles[k],) for k in redo])):
        out[k] = result
    for k in np.flatnonzero(proven):
        margin = min(d_obs[k] - deployed.alpha_o, d_ctl[k] - deployed.alpha_c)
        out[k] = FailureResult((singles[k],), float(lam_min[k]), (), True, float(d_obs[k]), float(d_ctl[k]), None, (),
                               float(margin))
    return out


def what_if(topology: Topology, deployed: Deployed, pairs: bool = False) -> WhatIf:
    """Re-certify ``deployed`` gains after every single failure (and, with ``pairs``, double ones).

    Parameters
    ----------
    topology : Topology
        The nominal topology.
    deployed : Deployed
        The gains on the vehicles and the decay rates they must achieve.
    pairs : bool
        Also every pair of single failures, up to ``PAIRS_LIMIT`` (a seeded sample beyond).
    """
    check_size(topology)
    singles = failures_of(topology)
    if topology.n_followers <= EVERY_FAILURE_LIMIT or topology.schedule is not None:
        single_results = recertified_failures(topology, deployed, [(f,) for f in singles])
    else:
        single_results = _fast(topology, deployed, singles)
    pair_results, total = None, 0
    if pairs:
        cases, total = pair_cases(topology, singles)
        pair_results = ranked(recertified_failures(topology, deployed, cases))
    return WhatIf(topology, deployed, ranked(single_results), pair_results, total)
