"""certificate — the certificate from the numbers: do *these* gains hold for *this* topology?

Given channel gains ``(L_s, K_s)`` and the decay rates they must achieve (the ones they were
designed for), a topology is certified when, recomputed here in NumPy from nothing but the
numbers (SPEC A7.2–A7.5):

1. for every mode and every eigenvalue λ > 0 of ``H_σ``, the achieved decays
   ``−max Re eig(A_s − λ L_s C_s) ≥ α_o`` and ``−max Re eig(A_0s + λ B_0s K_s) ≥ α_c`` (the roots of
   the blocks' characteristic polynomials, :mod:`uuvsynth.lmi.channel`);
2. Assumption 2 (fixed) or 3 (switching) holds;
3. a cyclic schedule's one-period monodromy radii are below 1; a random-order one's all-orders
   bound is (sufficient only).

A gains file's own ``certified`` flag is never trusted: it is compared with this verdict. The
design-time certificate (:mod:`uuvsynth.certificate.checks`) adds the LMI residuals to the same checks;
both are one :class:`~uuvsynth.certificate.verdict.Certificate`. :func:`certify_gains` batches many
small topologies: their structure matrices are stacked, so spectra, components and decays are a
handful of array operations for all of them at once; the single and the batched routes share their
helpers here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import TopologyError
from ..graph.kernel import (
    DENSE_LIMIT,
    component_labels,
    degrees,
    gershgorin,
    matrices,
    mode_edges,
    reached,
    unpinned_roots,
)
from ..graph.topology import brief, topology_graphs
from ..io.config import Topology
from ..lmi.channel import Gains, controller_decay, interval_decay, observer_decay
from .anyorder import any_order_certificate, witness_text
from .network import network_certificate
from .periodic import all_orders_bound, schedule_monodromy
from .verdict import Certificate, Check, CheckKind, add_network, failed

if TYPE_CHECKING:
    from ..graph.spectra import Analysis

EIG_TOL = 1e-8  # (1/s) slack on the decay-rate checks: rounding of the roots of well-scaled blocks
STACK_ENTRIES = 4_000_000  # matrix entries stacked at once (32 MB): larger batches are cut in chunks


@dataclass(frozen=True)
class Deployed:
    """Gains to re-certify, with the decay rates they must achieve.

    Attributes
    ----------
    gains : Gains
    alpha_o, alpha_c : float
        Required observer and controller decay rates (1/s): those the gains were designed for.
    source : str
        Where the gains come from (a file name), for messages.
    recorded : bool or None
        The verdict the gains file records; compared with the recomputed one, never trusted.
    """

    gains: Gains
    alpha_o: float
    alpha_c: float
    source: str = "<gains>"
    recorded: bool | None = None


def with_network(cert: Certificate, top: Topology, gains: Gains, graphs=None, settings=None) -> Certificate:
    """The certificate with the network certificate of ``top``'s network (or ``settings``') added:
    its verdict and reason join the others. Unchanged when the network is ideal.

    Raises
    ------
    ConfigError
        The network's hyper-period is too long to certify (:mod:`uuvsynth.certificate.network`).
    """
    s = settings or top.verify
    if s.ideal_network:
        return cert
    return add_network(cert, network_certificate(top, graphs or topology_graphs(top), gains, s))


def decay_passes(max_re: float, alpha: float) -> bool:
    """Decay at least α (up to EIG_TOL) and strictly stable even when α = 0."""
    return max_re <= -alpha + EIG_TOL and max_re < 0


@dataclass(frozen=True)
class _Mode:
    """What the checks need of one mode: its positive eigenvalues' worst decays."""

    name: str
    count: int  # positive eigenvalues
    lambda_min: float | None
    obs: tuple[float, float] | None  # (max Re, at λ); λ is NaN when the worst is over an interval
    ctl: tuple[float, float] | None
    unpinned: tuple[tuple[str, ...], ...]  # node names of components with eigenvalue 0
    interval: tuple[float, float] | None = None  # [lo, hi] tested for components whose spectrum is not listed


def _worst(decays: np.ndarray, lam: np.ndarray) -> tuple[float, float]:
    k = int(np.nanargmin(decays))
    return float(-decays[k]), float(lam[k])


def _mode(name: str, lam: np.ndarray, gains: Gains, unpinned, intervals=None, count: int | None = None) -> _Mode:
    """Worst decays over the listed eigenvalues ``lam`` and, for components whose spectrum is not
    listed, over the intervals ``(lo, hi)`` (arrays) that hold their ``count`` eigenvalues."""
    lo, hi = intervals if intervals is not None else (np.zeros(0), np.zeros(0))
    if lam.size + lo.size == 0:
        return _Mode(name, 0, None, None, None, unpinned)
    obs_bound, ctl_bound = interval_decay(gains.L_s, gains.K_s, lo, hi) if lo.size else (lo, lo)
    at = np.r_[lam, np.full(lo.size, np.nan)]  # over an interval the worst λ is not one eigenvalue
    obs = _worst(np.r_[observer_decay(gains.L_s, lam), obs_bound], at)
    ctl = _worst(np.r_[controller_decay(gains.K_s, lam), ctl_bound], at)
    return _Mode(name, lam.size if count is None else count, float(np.min(np.r_[lam, lo])), obs, ctl, unpinned,
                 (float(lo.min()), float(hi.max())) if lo.size else None)


def _unpinned_notes(m: _Mode) -> list[str]:
    """Components of a mode the leader does not reach: each named, or counted when there are many."""
    if len(m.unpinned) <= 3:
        return [f"mode {m.name}: eigenvalue 0 on component {{{brief(c)}}} (not reached by the leader in this mode)"
                for c in m.unpinned]
    size = sum(len(c) for c in m.unpinned)
    return [f"mode {m.name}: eigenvalue 0 on {len(m.unpinned):,} components of {size:,} followers not reached by "
            f"the leader in this mode, e.g. {{{brief(m.unpinned[0])}}}"]


def _certificate(top: Topology, modes: list[_Mode], assumption: Check, unreachable: tuple[str, ...],
                 deployed: Deployed, graphs=None) -> Certificate:
    """Checks, notes and verdict from the per-mode worst decays and the assumption."""
    g = deployed.gains
    checks: list[Check] = []
    for m in modes:
        for kind, worst, alpha in ((CheckKind.OBSERVER_DECAY, m.obs, deployed.alpha_o),
                                   (CheckKind.CONTROLLER_DECAY, m.ctl, deployed.alpha_c)):
            if worst is not None:
                where = (f"worst at λ = {worst[1]:.6g}" if math.isfinite(worst[1]) else
                         f"worst over the interval [{m.interval[0]:.6g}, {m.interval[1]:.6g}]")
                passed = decay_passes(worst[0], alpha)
                checks.append(Check(kind, f"{kind.value}, mode {m.name}", worst[0], -alpha, passed,
                                    f"max Re eig over {m.count} eigenvalues λ > 0; {where}"))
    checks.append(assumption)
    notes = [note for m in modes for note in _unpinned_notes(m)]
    mono, any_order, sched = None, None, top.schedule
    if sched is not None:
        graphs = graphs or topology_graphs(top)
        try:
            if sched.order == "cyclic":
                mono = schedule_monodromy(graphs, sched, g.L_s, g.K_s)
                checks += _monodromy_checks(mono)
            elif sched.order == "any":
                any_order = any_order_certificate(graphs, sched, g)
                checks += _any_order_checks(any_order)
            else:
                b_obs, b_ctl, mm = all_orders_bound(graphs, sched, g.L_s, g.K_s)
                for name, b in (("obs", b_obs), ("ctl", b_ctl)):
                    checks.append(Check(CheckKind.ALL_ORDERS_BOUND, f"all-orders bound {name}", b, 1.0, b < 1.0,
                                        f"max ‖product of {mm} transitions‖₂^(1/{mm}) (sufficient, not exact)"))
                notes.append("random-order schedule: no exact test; the all-orders bound is sufficient only, "
                             "and `uuvsynth verify` gives statistical evidence")
        except TopologyError as exc:  # too large to test: not certified, and the reason says why
            kind = {"cyclic": CheckKind.MONODROMY, "any": CheckKind.ANY_ORDER}.get(sched.order,
                                                                               CheckKind.ALL_ORDERS_BOUND)
            checks.append(Check(kind, f"{kind.value} not computed", float("nan"), 1.0, False, str(exc)))
    reasons = failed(checks)
    lambda0, lambda0_mode, weakest, ctl = float("nan"), "", None, None
    for m in modes:  # the least λ and the least decays over the modes, in one pass
        if m.lambda_min is None:
            continue
        if not m.lambda_min >= lambda0:  # also true while lambda0 is NaN
            lambda0, lambda0_mode = m.lambda_min, m.name
        if weakest is None or m.obs[0] > weakest.obs[0]:
            weakest = m
        ctl = m.ctl[0] if ctl is None else max(ctl, m.ctl[0])
    return Certificate(
        file=top.source, certified=not reasons, reasons=reasons, checks=tuple(checks), notes=tuple(notes),
        monodromy=mono, lambda0=float(lambda0), lambda0_mode=lambda0_mode,
        decay_obs=None if weakest is None else -weakest.obs[0], decay_ctl=None if ctl is None else -ctl,
        binding=None if weakest is None else (weakest.name, weakest.obs[1]),
        alpha_o=deployed.alpha_o, alpha_c=deployed.alpha_c, unreachable=unreachable, any_order=any_order,
    )


def _any_order_checks(ao) -> list[Check]:
    """(57)'s two error systems over every admissible signal: certified below 0, refuted at or above."""
    out = []
    for key, short in (("observer", "obs"), ("tracking", "ctl")):
        b = ao.bounds[key]
        value = b.lower if b.verdict == "refuted" else (math.nan if b.upper is None else b.upper)
        detail = (f"worst growth rate over every admissible signal (window {ao.window:g} s) in [{b.lower:.4g}, "
                  f"{b.upper_text}] 1/s — {b.verdict}; lower: {witness_text(b.witness, ao.names)}; upper: {b.method}")
        if b.verdict == "undecided":
            detail += ("; what narrows it: a shorter schedule.window or longer dwells (fewer signals), or gains "
                       "searched for every order (design.for_any_order)")
        out.append(Check(CheckKind.ANY_ORDER, f"any-order rate {short}", value, 0.0, b.verdict == "certified",
                         detail))
    return out


def _monodromy_checks(mono) -> list[Check]:
    """ρ(Φ_obs), ρ(Φ_ctl) against the limit of how they were obtained; an unresolved one says what is known."""
    out = []
    for name, r, rate in (("obs", mono.obs, mono.rate_obs), ("ctl", mono.ctl, mono.rate_ctl)):
        where = f"one period {mono.period:g} s, " + ("" if rate is None else f"rate {rate:.4g} 1/s, ")
        value = math.nan if r.rho is None else r.rho
        detail = (where + mono.description if r.rho is not None else
                  f"ρ_{name} {r.unresolved()}; {where}{mono.method.value}")
        out.append(Check(CheckKind.MONODROMY, f"monodromy rho_{name}", value, mono.limit, bool(r.stable), detail))
    return out


def _assumption(name: str, fixed: bool, lam_min: float, unreachable: tuple[str, ...]) -> Check:
    what = "H" if fixed else "the sum of H over one cycle"
    return Check(CheckKind.ASSUMPTION, name, lam_min, 0.0, not unreachable,
                 f"smallest eigenvalue of {what}" + (f"; unreachable: {', '.join(unreachable)}" if unreachable else ""))


def _analysed_mode(m, graph, gains: Gains) -> _Mode:
    """A mode of an analysis: listed eigenvalues exactly, the others over ``[λ_min, Gershgorin]``."""
    unpinned = tuple(c.names for c in m.components if not c.pinned)
    if m.positive is not None:
        return _mode(m.name, m.positive, gains, unpinned)
    listed = [c.positive for c in m.components if c.positive is not None]
    big = [c for c in m.components if c.positive is None]
    lo = np.array([c.lambda_min for c in big])
    hi = np.array([gershgorin(graph.H[c.nodes][:, c.nodes]) for c in big])
    return _mode(m.name, np.concatenate(listed) if listed else np.zeros(0), gains, unpinned, (lo, hi), m.count)


def certify_analysis(analysis: Analysis, deployed: Deployed) -> Certificate:
    """The certificate from the numbers for one analysed topology (any size).

    Components whose spectrum is not listed (more than ``spectra.SPECTRUM_LIMIT`` followers) are
    tested over the whole interval from their ``λ_min`` (a lower bound) to Gershgorin's bound:
    exact Routh–Hurwitz conditions over an interval (:func:`uuvsynth.lmi.channel.decays_at_least`),
    so nothing between the extremes escapes.
    """
    top = analysis.topology
    modes = [_analysed_mode(m, g, deployed.gains) for m, g in zip(analysis.modes, analysis.graphs)]
    a = analysis.assumption
    return _certificate(top, modes, _assumption(a.name, top.schedule is None, a.lambda_min, a.unreachable),
                        a.unreachable, deployed, analysis.graphs)


# --------------------------------------------------------------------------------------------------
# Many small topologies at once
# --------------------------------------------------------------------------------------------------


def _structure(n: int, parts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's stacked ``H`` (B, n, n), component labels and reached flags (B, n) of graphs
    given as lists of modes (one mode, or a cycle's modes summed)."""
    k, i, j, w, b = mode_edges(n, parts)
    H = matrices(n, k, i, j, w, degrees(n, len(parts), k, i, j, w) + b, -1.0)
    labels = component_labels(n, len(parts), k, i, j)
    return H, labels, reached(labels, b)


def _row_worst(decays: np.ndarray, lam: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Per row: (max Re = −least decay, λ where it is least), shape (B, 2); NaN entries are skipped."""
    filled = np.where(np.isnan(decays), np.inf, decays)
    k = np.argmin(filled, axis=1)
    return np.stack([-filled[rows, k], lam[rows, k]], axis=1)


def _batch(tops: list[Topology], deployed: Deployed) -> list[Certificate]:
    n = tops[0].n_followers
    owner = [(t, m) for t, top in enumerate(tops) for m in range(len(top.modes))]
    H, labels, pinned = _structure(n, [[tops[t].modes[m]] for t, m in owner])
    roots = unpinned_roots(labels, pinned)
    zeros = roots.sum(axis=1)  # one structural zero per unpinned component
    eig = np.linalg.eigvalsh(H)
    positive = np.arange(n)[None, :] >= zeros[:, None]  # the zeros are the smallest eigenvalues
    lam = np.where(positive, eig, np.nan)
    g = deployed.gains
    rows = np.arange(len(owner))
    worst_obs = _row_worst(observer_decay(g.L_s, lam), lam, rows)
    worst_ctl = _row_worst(controller_decay(g.K_s, lam), lam, rows)
    lam_min = eig[rows, np.minimum(zeros, n - 1)]
    # Assumption 2 is about the one mode; Assumption 3 about the union over one cycle.
    first_row = np.cumsum([0] + [len(top.modes) for top in tops])[:-1]
    switching = [t for t, top in enumerate(tops) if top.schedule is not None]
    reached_u = pinned[first_row].copy()
    lam_u = np.where(zeros[first_row] > 0, 0.0, eig[first_row, 0])
    if switching:
        cycles = [[tops[t].modes[k] for k in sorted(set(tops[t].schedule.sequence))] for t in switching]
        H_u, _, reached_u[switching] = _structure(n, cycles)
        lam_u[switching] = np.linalg.eigvalsh(H_u)[:, 0]
    per_top: list[list[_Mode]] = [[] for _ in tops]
    for row, (t, m) in enumerate(owner):
        top = tops[t]
        unpinned = ()
        if zeros[row]:
            comp = [np.flatnonzero(labels[row] == r) for r in np.flatnonzero(roots[row])]
            unpinned = tuple(tuple(top.followers[i] for i in c) for c in comp)
        count = n - int(zeros[row])
        if count == 0:
            per_top[t].append(_Mode(top.modes[m].name, 0, None, None, None, unpinned))
            continue
        per_top[t].append(_Mode(top.modes[m].name, count, float(lam_min[row]), tuple(worst_obs[row].tolist()),
                                tuple(worst_ctl[row].tolist()), unpinned))
    out = []
    for t, top in enumerate(tops):
        name = "Assumption 2" if top.schedule is None else "Assumption 3"
        unreachable = tuple(top.followers[i] for i in np.flatnonzero(~reached_u[t]))
        out.append(_certificate(top, per_top[t], _assumption(name, top.schedule is None, float(lam_u[t]), unreachable),
                                unreachable, deployed))
    return out


def certify_gains(deployed: Deployed, topologies) -> list[Certificate]:
    """Re-certify given gains against each topology, from the numbers only (NumPy).

    Parameters
    ----------
    deployed : Deployed
        The gains and the decay rates they must achieve.
    topologies : sequence of Topology
        Any number; those up to ``DENSE_LIMIT`` followers are processed together, grouped by size.

    Returns
    -------
    list of Certificate
        One per topology, in order.
    """
    topologies = list(topologies)
    out: list[Certificate | None] = [None] * len(topologies)
    groups: dict[int, list[int]] = {}
    for k, top in enumerate(topologies):
        if top.n_followers <= DENSE_LIMIT:
            groups.setdefault(top.n_followers, []).append(k)
        else:
            from ..graph.spectra import analyze  # large fleets only: the batch needs no per-component spectra

            out[k] = certify_analysis(analyze(top), deployed)
    for n, idx in groups.items():
        modes = max(len(topologies[k].modes) for k in idx)
        chunk = max(1, STACK_ENTRIES // (n * n * (modes + 1)))
        for start in range(0, len(idx), chunk):
            part = idx[start:start + chunk]
            for k, cert in zip(part, _batch([topologies[k] for k in part], deployed)):
                out[k] = cert
    return out
