"""certificate — one hyper-period of the network's event model: the lifted period map and its radius ρ.

The period map is applied to blocks of vectors: to the identity (dense ρ by ``eigvals``) for lifted
states up to ``DENSE_LIFTED``, to single vectors for ARPACK above it (long delays: many samples in
flight), within a time budget ``BUDGET`` that ends in a stated "undecided" rather than a hang. An
Arnoldi ρ must stay below ``1 − ARNOLDI_MARGIN`` (the monodromy's rule, :mod:`uuvsynth.certificate.arnoldi`).
A hyper-period longer than ``HYPERPERIOD_LIMIT`` steps is refused, naming the rates that would fit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from math import lcm

import numpy as np

from ..errors import ConfigError
from ..lmi.channel import Gains
from .arnoldi import ARNOLDI_MARGIN, ARNOLDI_TOL
from .events import (
    SEND,
    SENSE,
    SENSED,
    Events,
    hyper_period,
    mode_signal,
    sample_period,
)
from .netmodel import _links, _Model

HYPERPERIOD_LIMIT = 200_000  # steps of verify.dt in one hyper-period (200 s at the default dt = 1 ms)
DENSE_LIFTED = 1500  # lifted-state dimension up to which the period map is formed and eigvals used
BUDGET = 20.0  # seconds the matrix-free (Arnoldi) radius may take before the answer is "undecided"
NET_EIGS = 12  # eigenvalues the matrix-free radius converges: large fleets' leading ones come in clustered
# conjugate pairs, and asking for one (k = 1) converged slowly, to the second pair or not at all (docs)
NET_BASIS = 150  # its Krylov basis (1,000 followers: about 1,000 period maps for 12, either design)
FITTING_RATES = 6  # rates listed when the hyper-period is too long

NICE_RATES = (0.1, 0.2, 0.25, 0.5, 1, 2, 2.5, 4, 5, 8, 10, 12.5, 20, 25, 40, 50, 100, 200, 250, 500, 1000)


@dataclass(frozen=True)
class Radius:
    """ρ of one law's period map.

    Attributes
    ----------
    rho : float or None
        Spectral radius per hyper-period; None when undecided (time budget spent).
    method : str
        ``"dense"`` or ``"Arnoldi"`` (or why it is undecided).
    size : int
        Dimension of the lifted state.
    """

    rho: float | None
    method: str
    size: int

    @property
    def limit(self) -> float:
        return 1.0 if self.method == "dense" else 1.0 - ARNOLDI_MARGIN

    @property
    def stable(self) -> bool | None:
        return None if self.rho is None else self.rho < self.limit


@dataclass(frozen=True)
class _Window:
    """One hyper-period of the event model from the grid index ``start`` on.

    ``segments``: (actions at the segment's first index, active mode, steps to the next index).
    ``in_flight``: samples in flight at ``start`` (sensing, comms); ``comms_lag``: steps from a
    broadcast to its delivery.
    """

    start: int
    steps: int
    segments: tuple[tuple[tuple[str, ...], int, int], ...]
    in_flight: tuple[int, int]
    comms_lag: int = 0


def _window(topology, sensing, comms, dt: float, period: int) -> _Window:
    lags = [round(s.latency / dt) for s in (sensing,) if not s.ideal] + [round(c.delay / dt) for c in (comms,)
                                                                          if not c.ideal]
    start = period * -(-max(lags + [0]) // period)  # a whole number of periods, past every lag
    end = start + period
    ev = Events.of(sensing, comms, dt, end)
    modes = mode_signal(topology, end, dt, 0)  # cyclic or fixed: no draw
    cuts = set(ev.instants[(ev.instants >= start) & (ev.instants < end)].tolist())
    cuts |= set((np.flatnonzero(np.diff(modes[start:end])) + start + 1).tolist()) | {start}
    cuts = sorted(cuts)
    segments = tuple((ev.at(k), int(modes[k]), nxt - k) for k, nxt in zip(cuts, cuts[1:] + [end]))
    flight = []
    for timing in (ev.sensing, ev.comms):
        if timing is None:
            flight.append(0)
            continue
        s = timing.sample
        flight.append(int(np.sum((s < start) & (s + timing.lag >= start))))
    return _Window(start, period, segments, (flight[0], flight[1]), 0 if ev.comms is None else ev.comms.lag)


class _PeriodMap:
    """The lifted transition over one window, applied to blocks of vectors (D, k)."""

    def __init__(self, model: _Model, window: _Window, dt: float):
        self.m, self.w, self.dt = model, window, dt
        self.ms = model.ms
        self.mc = 2 * model.n if model.comms else 0
        self.size = model.nz + window.in_flight[0] * self.ms + window.in_flight[1] * self.mc
        self.samples = sum(SENSE in actions for actions, _, _ in window.segments)  # noise draws per period

    def __call__(self, Z: np.ndarray, noise: np.ndarray | None = None, observe=None) -> np.ndarray:
        """The period map on the columns of Z (D, k).

        ``noise`` (samples · links, k): the noise each sensing sample of the window adds, per link;
        ``observe(z, mode, steps)`` is called with the loop's state at the start of each interval.
        """
        m, (fs, fc) = self.m, self.w.in_flight
        draws = iter(np.split(noise, self.samples)) if noise is not None else None
        z = Z[:m.nz]
        cut = m.nz + fs * self.ms
        fifo_s = list(np.split(Z[m.nz:cut], fs)) if fs else []
        fifo_c = list(np.split(Z[cut:], fc)) if fc else []
        hs = slice(m.s0, m.s0 + self.ms)
        hc = slice(m.c0, m.c0 + self.mc)
        for actions, mode, steps in self.w.segments:
            for action in actions:  # the order of the event model
                if action == SENSE:
                    sample = z[m.sample_rows]
                    if m.noise_links:
                        sample = np.concatenate([sample, next(draws) if draws is not None else
                                                 np.zeros((m.noise_links,) + z.shape[1:])])
                    fifo_s.append(sample.copy())
                elif action == SENSED:
                    z = z.copy()
                    z[hs] = fifo_s.pop(0)
                elif action == SEND:
                    fifo_c.append(z[m.packet_rows].copy())
                else:
                    z = z.copy()
                    z[hc] = fifo_c.pop(0)
                    if m.extrapolate:  # predicted over its age at delivery: p + v · lag
                        n = m.n
                        z[m.c0:m.c0 + n] += (self.w.comms_lag * self.dt) * z[m.c0 + n:m.c0 + 2 * n]
            if observe is not None:
                observe(z, mode, steps)
            z = m.propagate(mode, steps, self.dt, z)
        return np.concatenate([z] + fifo_s + fifo_c)


def _radius(op: _PeriodMap, budget: float) -> Radius:
    if op.size <= DENSE_LIFTED:
        Phi = op(np.eye(op.size))
        return Radius(float(np.max(np.abs(np.linalg.eigvals(Phi)))), "dense", op.size)

    def matvec(x):
        if np.iscomplexobj(x):
            return op(x.real[:, None])[:, 0] + 1j * op(x.imag[:, None])[:, 0]
        return op(x[:, None])[:, 0]

    rho, why = _arpack(matvec, op.size, budget, np.random.default_rng(0).standard_normal(op.size), k=NET_EIGS)
    if rho is None:
        return Radius(None, f"undecided: Arnoldi on the {op.size:,}-dimensional lifted state {why}", op.size)
    return Radius(rho, "Arnoldi", op.size)


def _arpack(matvec, size: int, budget: float, v0: np.ndarray, k: int = 1, basis: int = NET_BASIS
            ) -> tuple[float | None, str]:
    """Largest |eigenvalue| of a linear map by ARPACK, converging the ``k`` largest (fewer on small
    maps) in a Krylov basis of ``basis`` vectors, or None with why (budget spent, no convergence).
    Maps of fewer than 4 dimensions, below ARPACK's minimum, are formed and ``eigvals`` used."""
    if size < 4:
        Phi = np.column_stack([matvec(e) for e in np.eye(size)])
        return float(np.max(np.abs(np.linalg.eigvals(Phi)))), ""
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

    deadline = time.perf_counter() + budget

    class _Spent(Exception):
        pass

    def timed(x):
        if time.perf_counter() > deadline:
            raise _Spent
        return matvec(np.asarray(x))

    lin = LinearOperator((size, size), matvec=timed, dtype=float)
    try:
        vals = eigs(lin, k=max(1, min(k, size - 3)), which="LM", tol=ARNOLDI_TOL, ncv=min(size - 1, basis),
                    return_eigenvectors=False, v0=v0)
    except _Spent:
        return None, f"did not converge within the {budget:g} s budget"
    except ArpackNoConvergence:
        return None, "did not converge"
    return float(np.max(np.abs(vals))), ""


def _too_long(topology, settings, parts: dict) -> ConfigError:
    """One line naming the key whose period is too long and the nearest rates that would fit."""
    dt = settings.dt
    rates = {"verify.sensing.rate": settings.sensing.rate, "verify.comms.rate": settings.comms.rate}
    given = [(key, rates[key], p) for key, p in parts.items() if key in rates and rates[key] is not None]
    key, rate, _ = max(given, key=lambda g: HYPERPERIOD_LIMIT + 1 if g[2] is None else g[2])
    others = [p for k, p in parts.items() if k != key and p is not None]
    steps = 1.0 / (rate * dt)
    candidates = {1.0 / (np.floor(steps) * dt), 1.0 / (np.ceil(steps) * dt)} | {
        r for r in NICE_RATES if rate / 2 <= r <= 2 * rate and r * dt <= 1}

    def fits(r: float) -> bool:
        own = sample_period(r, dt, HYPERPERIOD_LIMIT)
        return own is not None and lcm(own, *others) <= HYPERPERIOD_LIMIT

    near = sorted((r for r in candidates if fits(r)), key=lambda r: abs(np.log(r / rate)))[:FITTING_RATES]
    what = "; ".join(f"{k} = {r:g} Hz repeats " + ("not within the limit" if p is None else f"every {p:,} steps")
                     for k, r, p in given)
    return ConfigError(
        f"{topology.source}: {key}: the network's hyper-period (schedule cycle {parts['schedule']:,} steps of "
        f"verify.dt = {dt:g} s; {what}) exceeds the network certificate's limit of {HYPERPERIOD_LIMIT:,} steps; "
        f"rates near {rate:g} Hz that fit: " + ", ".join(f"{r:.10g}" for r in sorted(near)) + " Hz")


def certified_period(topology, settings) -> int:
    """Steps of the hyper-period of ``settings``' network on its grid (``events.hyper_period``).

    Raises
    ------
    ConfigError
        It exceeds ``HYPERPERIOD_LIMIT`` steps: one line naming the key and the rates that would fit.
    """
    s = settings
    period, parts = hyper_period(topology, s.sensing, s.comms, s.dt, HYPERPERIOD_LIMIT)
    if not period:
        raise _too_long(topology, s, parts)
    return period


def law_radius(topology, graphs, gains: Gains, settings, law: str = "deso", *, budget: float = BUDGET,
               model: _Model | None = None) -> Radius:
    """ρ of one law's linear closed loop over one hyper-period of ``settings``' network (any, ideal
    included: then it is the schedule's monodromy of the whole loop).

    A random-order schedule has no period: "undecided".

    Raises
    ------
    ConfigError
        The hyper-period exceeds ``HYPERPERIOD_LIMIT`` steps.
    """
    s = settings
    if topology.schedule is not None and topology.schedule.order == "random":
        return Radius(None, "undecided: a random-order schedule has no period (verify's Monte-Carlo covers it)", 0)
    window = _window(topology, s.sensing, s.comms, s.dt, certified_period(topology, s))
    model = model or _model(graphs, gains, law, s)
    return _radius(_PeriodMap(model, window, s.dt), budget)


def _model(graphs, gains: Gains, law: str, s) -> _Model:
    return _Model(tuple(graphs), _links(graphs), gains, law, not s.sensing.ideal, not s.comms.ideal,
                  s.comms.extrapolate)
