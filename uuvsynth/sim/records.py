"""sim — the recorder: measures of stacked runs at each record instant, and the trajectories.

The metrics' ingredients (error norms, peak inputs, saturation, closest approach) are computed at
each record instant, per run, from the state and the right-hand side's :class:`Extras`; whole
arrays are stored only when asked (``full``). :meth:`Recorder.trajectory` cuts one run out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.yamlio import N_DOF
from .actuators import Actuators
from .closedloop import ClosedLoop, Extras, Run, Segment
from .integrate import StepPlan
from .leader import Leader

FLUSH = 256  # record instants gathered before one write (a span of a sampled network holds about ten) ...
FLUSH_VALUES = 1 << 20  # ... or state values (8 MB; large fleets: a batch's arrays stay alive until written)
PAIRWISE_LIMIT = 64  # vehicles (leader included): closest approach by all pairs up to this, KD-tree above


@dataclass(frozen=True)
class Series:
    """Per-sample measures of one run, each of shape (S,) (``tau*``: (S, 5)).

    Attributes
    ----------
    e_p, e_v : ndarray
        ``max_i ‖p_i − p_0 − r_i‖`` (m, rad) and ``max_i ‖v_i − v_0‖`` (m/s, rad/s).
    e_d : ndarray or None
        ``max_i ‖d_i − d̂_i‖`` (DESO runs), with ``d`` the disturbance the DESO has to estimate.
    u_norm : ndarray
        ``max_i ‖u_i‖`` of the commanded input.
    tau, tau_applied : ndarray or None
        ``max_i |τ_k|`` demanded and applied per DOF (nonlinear model).
    saturated : ndarray of bool
        Some actuator of some vehicle is at its limit (demand beyond ``limits`` or ``accel_limit``).
    min_distance : ndarray
        Smallest distance between two vehicles, leader included (m).
    """

    e_p: np.ndarray
    e_v: np.ndarray
    e_d: np.ndarray | None
    u_norm: np.ndarray
    tau: np.ndarray | None
    tau_applied: np.ndarray | None
    saturated: np.ndarray
    min_distance: np.ndarray


@dataclass(frozen=True)
class Integration:
    """How a simulation was integrated (shared by its stacked runs).

    Attributes
    ----------
    plan : StepPlan
        Method, grid ``dt`` and the step ``h`` (a multiple of ``dt``, or a fraction of it for
        RK4 sub-steps of a stiff loop) with ``|h μ|``.
    error_estimate : float
        Largest embedded local-error estimate over the run, relative to ``max(1, max |state|)``
        (0 for exact propagation, which has no truncation error).
    steps : int
        RK4 steps (or exact propagations) taken.
    """

    plan: StepPlan
    error_estimate: float
    steps: int


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop run: time axis first, then ``[vehicle, channel]``.

    Attributes
    ----------
    model : {"linear", "nonlinear"}
    law : {"deso", "baseline"}
    seed : int
        Realisation (initial state, noise and loss streams).
    t : ndarray, shape (S,)
        Sample times (s).
    mode : ndarray of int, shape (S,)
        Active mode index at each sample.
    series : Series
        Measures at each sample (always recorded).
    p, v, d, u : ndarray, shape (S, N, 5) or None
        Outputs η_i (m, rad), earth-frame rates ``J(η_i) ν_i``, the disturbance the DESO has to
        estimate ``η̈ − u_DESO`` and the commanded input of (49); only with ``record=True``.
    x_hat : ndarray, shape (S, N, 5, 3) or None
        DESO estimates ``[p̂, v̂, d̂]`` (law "deso", recorded runs).
    nu, tau, tau_applied : ndarray, shape (S, N, 5) or None
        Body rates, demanded and applied generalised forces (nonlinear model, recorded runs).
    leader : Leader
        The leader's motion.
    integration : Integration
        Step and error estimate of the integration.
    offsets : ndarray, shape (N, 5)
        Formation offsets r_i.
    """

    model: str
    law: str
    seed: int
    t: np.ndarray
    mode: np.ndarray
    series: Series
    leader: Leader
    integration: Integration
    p: np.ndarray | None = None
    v: np.ndarray | None = None
    d: np.ndarray | None = None
    u: np.ndarray | None = None
    x_hat: np.ndarray | None = None
    nu: np.ndarray | None = None
    tau: np.ndarray | None = None
    tau_applied: np.ndarray | None = None
    offsets: np.ndarray | None = None

    @property
    def p0(self) -> np.ndarray:
        """Leader output at each sample, shape (S, 5)."""
        return self.leader.p(self.t[:, None])

    @property
    def v0(self) -> np.ndarray:
        """Leader rate at each sample, shape (S, 5)."""
        return np.array(self.leader.v(self.t[:, None]))


class Recorder:
    """Measures (always) and whole arrays (``full``) of stacked runs at each record instant."""

    def __init__(self, loop: ClosedLoop, runs, samples: int, full: bool, actuators: Actuators):
        R, n = loop.R, loop.n
        self.loop, self.runs, self.full, self.act = loop, runs, full, actuators
        self.scalar = {k: np.full((samples, R), np.nan) for k in ("e_p", "e_v", "e_d", "u_norm", "min_distance")}
        self.sat = np.zeros((samples, R), dtype=bool)
        self.tau = np.full((samples, R, N_DOF), np.nan)
        self.tau_applied = np.full((samples, R, N_DOF), np.nan)
        self.arrays = {}
        if full:
            shape = (samples, R * n, N_DOF)
            self.arrays = {k: np.full(shape, np.nan) for k in ("p", "v", "d", "u", "nu", "tau", "tau_applied")}
            self.arrays["x_hat"] = np.empty((samples, R * n, N_DOF, 3))
        self._pending, self._next, self._count, self._values, self._kind = [], 0, 0, 0, None

    def add(self, j: int, t: np.ndarray, X: np.ndarray, ex: Extras | None = None, seg: Segment | None = None) -> None:
        """Record the instants ``t`` (J,) as records ``j, …, j + J − 1``: the states ``X``
        ((J, R·N, 5, K), or (R·N, 5, K) for one instant with its extras, copied) and the right-hand
        side's extras of the same, or the ``seg`` they are under (linear batches, not copied: the
        extras of all gathered records are then evaluated together, one right-hand side for many
        spans, at the next write). Consecutive records are gathered and written ``FLUSH`` instants
        at a time, in one vectorised pass (:meth:`flush`; reading a trajectory flushes)."""
        kind = None if seg is None else seg.pattern  # records stack with records of their own kind
        if self._pending and (j != self._next or kind != self._kind):
            self.flush()
        if X.ndim == 3:  # one instant of a stepwise walk, whose state moves on in place
            X, ex = X[None].copy(), Extras(*(None if a is None else a[None].copy() for a in ex.parts))
        self._pending.append((t, X, ex if seg is None else seg))
        self._next, self._kind = j + len(t), kind
        self._count += len(t)
        self._values += X.size
        if self._count >= FLUSH or self._values >= FLUSH_VALUES:
            self.flush()

    def flush(self) -> None:
        """Write the gathered records."""
        if not self._pending:
            return
        pending, self._pending, self._count, self._values = self._pending, [], 0, 0
        times, states, given = zip(*pending)
        t, X = _joined(times), _component_major(states)
        if self._kind is not None:  # the extras of every gathered record: one right-hand side
            ex = self.loop.extras(t[:, None, None], X, Segment.stack(given, [a.size for a in times]))
        else:
            ex = Extras(*(None if a[0] is None else _joined(a) for a in zip(*(e.parts for e in given))))
        self._write(self._next - len(t), t, X, ex)

    def _write(self, j: int, t: np.ndarray, X: np.ndarray, ex: Extras) -> None:
        """Records ``j, …`` of the instants ``t`` (J,), states X (J, R·N, 5, K) and extras (J, …)."""
        loop, R, n, J = self.loop, self.loop.R, self.loop.n, len(t)
        rec = slice(j, j + J)
        p0, v0 = loop.leader.p(t[:, None, None, None]), loop.leader.v(t[:, None, None, None])
        per_run = lambda a: a.reshape(J, R, n, -1)  # noqa: E731
        d = ex.eta_ddot - ex.u_deso  # what the DESO has to estimate: the plant's η̈ less its input
        self.scalar["e_p"][rec] = _max_norm(per_run(X[..., 0] - loop.offsets) - p0)
        self.scalar["e_v"][rec] = _max_norm(per_run(ex.v) - v0)
        self.scalar["e_d"][rec] = _max_norm(per_run(d - X[..., 4]))
        self.scalar["u_norm"][rec] = _max_norm(per_run(ex.u))
        self.scalar["min_distance"][rec] = _closest(per_run(X[..., 0])[..., :3], p0[..., :3])
        lin_runs = loop.n_lin // n
        if self.act.accel_limit is not None and lin_runs:
            u_lin = np.abs(per_run(ex.u)[:, :lin_runs])
            self.sat[rec, :lin_runs] = (u_lin > self.act.accel_limit).any(axis=(2, 3))
        if ex.tau is not None:
            tau = np.abs(ex.tau).reshape(J, R - lin_runs, n, N_DOF)
            self.tau[rec, lin_runs:] = tau.max(axis=2)
            self.tau_applied[rec, lin_runs:] = np.abs(ex.tau_applied).reshape(J, R - lin_runs, n, N_DOF).max(axis=2)
            if self.act.limits is not None:
                self.sat[rec, lin_runs:] = (tau > self.act.limits).any(axis=(2, 3))
        if self.full:
            a, rows = self.arrays, (J, R * n, N_DOF)
            a["p"][rec], a["v"][rec] = X[..., 0].reshape(rows), ex.v.reshape(rows)
            a["d"][rec], a["u"][rec] = d.reshape(rows), ex.u.reshape(rows)
            a["x_hat"][rec] = X[..., 2:5].reshape(rows + (3,))
            if ex.tau is not None:
                a["nu"][rec, loop.n_lin:], a["tau"][rec, loop.n_lin:] = X[:, loop.n_lin:, :, 1], ex.tau
                a["tau_applied"][rec, loop.n_lin:] = ex.tau_applied

    def trajectory(self, r: int, run: Run, seed: int, t: np.ndarray, modes: np.ndarray, offsets: np.ndarray,
                   integration: Integration):
        self.flush()
        vehicle, deso = run.model == "nonlinear", run.law == "deso"
        sc = {k: v[:, r] for k, v in self.scalar.items()}
        series = Series(e_p=sc["e_p"], e_v=sc["e_v"], e_d=sc["e_d"] if deso else None, u_norm=sc["u_norm"],
                        tau=self.tau[:, r] if vehicle else None,
                        tau_applied=self.tau_applied[:, r] if vehicle else None,
                        saturated=self.sat[:, r], min_distance=sc["min_distance"])
        arrays = {}
        if self.full:
            rows = slice(r * self.loop.n, (r + 1) * self.loop.n)
            a = self.arrays
            arrays = dict(p=a["p"][:, rows], v=a["v"][:, rows], d=a["d"][:, rows], u=a["u"][:, rows],
                          x_hat=a["x_hat"][:, rows] if deso else None)
            if vehicle:
                arrays.update(nu=a["nu"][:, rows], tau=a["tau"][:, rows], tau_applied=a["tau_applied"][:, rows])
        return Trajectory(run.model, run.law, seed, t, modes, series, self.loop.leader, integration, offsets=offsets,
                          **arrays)


def _joined(arrays) -> np.ndarray:
    """The arrays end to end along their first axis (one alone is not copied)."""
    return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)


def _component_major(states) -> np.ndarray:
    """The states (each (J, R·N, 5, K)) end to end along time, stored component-major: each
    ``X[..., c]`` is contiguous. The right-hand side and the measures read one component at a time,
    and on many stacked runs a strided component costs a pass over the whole state."""
    shape = (sum(len(x) for x in states),) + states[0].shape[1:]
    out = np.empty(shape[-1:] + shape[:-1])
    j = 0
    for x in states:
        out[:, j:j + len(x)] = np.moveaxis(x, -1, 0)
        j += len(x)
    return np.moveaxis(out, 0, -1)


def _max_norm(a: np.ndarray) -> np.ndarray:
    """``max_i ‖a[…, r, i]‖`` of each run r: (…, R, N, m) → (…, R), the values of ``np.linalg.norm(a, axis=-1)
    .max(axis=-1)`` without its per-call overhead (√ is monotonic and correctly rounded: √max = max √, bit for bit)."""
    return np.sqrt(np.add.reduce(a * a, axis=-1).max(axis=-1))


def _closest(pos: np.ndarray, leader: np.ndarray) -> np.ndarray:
    """Smallest distance between two vehicles (leader included) of each run and instant:
    pos (J, R, N, 3), leader (J, 1, 1, 3) → (J, R)."""
    allpos = np.concatenate([np.broadcast_to(leader, pos.shape[:2] + (1, 3)), pos], axis=2)
    m = allpos.shape[2]
    if m <= PAIRWISE_LIMIT:
        d2 = np.full(allpos.shape[:2], np.inf)
        for a in range(m - 1):  # the pairs (a, b > a) by slices: no gathered copies of the positions
            diff = allpos[:, :, a + 1:] - allpos[:, :, a:a + 1]
            np.minimum(d2, np.add.reduce(diff * diff, axis=3).min(axis=2), out=d2)
        return np.sqrt(d2)  # √ is monotonic: √min = min √
    from scipy.spatial import cKDTree

    return np.array([[cKDTree(x).query(x, k=2)[0][:, 1].min() for x in runs] for runs in allpos])

