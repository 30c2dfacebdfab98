"""sim — the stepper and the guards: crossing one interval between events, and what stops a run.

:class:`Stepper` advances the stacked state from one grid index to a later one under the
segment's constant inputs: classical RK4 (with ``divisions`` sub-steps of a stiff loop) and its
embedded error estimate, or exact propagation of the linear rows (:class:`ExactLinear`), with RK4
for a step where an input limit binds. :class:`Guards` turn a pitch near ±90° or a non-finite
state into a :class:`~uuvsynth.errors.SimulationError` that names the run and the follower.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import SimulationError
from .closedloop import ClosedLoop, Segment
from .integrate import ExactLinear, StepPlan, rk4
from .models import COS_THETA_MIN


class Stepper:
    """The state of stacked runs and its integration across intervals.

    Parameters
    ----------
    loop : ClosedLoop
    steps : StepPlan
        ``multiple`` grid steps at a time, by RK4 or exact propagation (``method == "exact"``).
    fallback : StepPlan or None
        With exact propagation: the RK4 plan of a step where an input limit binds (None: none can).
    propagator : ExactLinear or None
        With ``steps.method == "exact"``.
    X : ndarray, shape (R·N, 5, K)
        Initial state.

    Attributes
    ----------
    k1 : ndarray or None
        ``f(t, X)`` when known already (a record evaluated it): the next RK4 step's first stage.
    error : float
        Largest embedded local-error estimate so far, relative to ``max(1, max |X|)``.
    taken : int
        RK4 steps (or exact propagations) taken.
    """

    def __init__(self, loop: ClosedLoop, steps: StepPlan, fallback: StepPlan | None,
                 propagator: ExactLinear | None, X: np.ndarray):
        self.loop, self.steps, self.fallback, self.propagator, self.X = loop, steps, fallback, propagator, X
        self.dt = steps.dt
        self.k1 = self.k4 = None
        self.h_last, self.error, self.taken, self.bound = 0.0, 0.0, 0, False

    def restart(self) -> None:
        """The right-hand side jumps here: no error estimate across it; limits re-checked."""
        self.k1 = self.k4 = None
        self.bound = False

    def across(self, k: int, m: int, seg: Segment) -> None:
        """From grid index ``k`` to ``k + m`` under ``seg``."""
        if self.propagator is None:
            self._rk4_over(k, m, self.steps.divisions, seg)
            return
        dt = self.dt
        X_next = self.propagator.advance(k * dt, m * dt, self.X, seg.mode, seg.d_base, seg.held)
        if self.fallback is not None:  # a limit binding at either end: this step by RK4
            self.bound = self.bound or self._binds(k * dt, self.X, seg)
            if self.bound or self._binds((k + m) * dt, X_next, seg):
                self.k1 = self.k4 = None
                self._rk4_over(k, m, self.fallback.divisions * -(-m // self.fallback.multiple), seg)
                self.bound = self._binds((k + m) * dt, self.X, seg)
                X_next = self.X
        self.X = X_next
        self.taken += 1

    def _binds(self, t: float, X: np.ndarray, seg: Segment) -> bool:
        """Some linear row's input is beyond ``accel_limit`` at t (exact propagation is invalid)."""
        return bool(np.any(np.abs(self.loop.rates(t, X, seg, full=True)[1].u) > self.loop.act.accel_limit))

    def _rk4_over(self, k: int, m: int, divisions: int, seg: Segment) -> None:
        def rhs(t: float, state: np.ndarray) -> np.ndarray:
            return self.loop.rates(t, state, seg)

        h = m * self.dt / divisions
        for i in range(divisions):
            t = k * self.dt + i * h
            if self.k1 is None:
                self.k1 = rhs(t, self.X)
            if self.k4 is not None:  # embedded third-order estimate: k1 here is the last step's k5
                self.error = max(self.error, self.h_last / 6 * float(np.max(np.abs(self.k1 - self.k4)))
                                 / max(1.0, float(np.max(np.abs(self.X)))))
            self.X, self.k4 = rk4(rhs, t, self.X, h, self.k1)
            self.k1, self.h_last = None, h
            self.taken += 1


class Guards:
    """What ends a run: a non-finite state, or a pitch where the feedback linearisation is singular.

    ``where(i)`` names stacked row ``i`` (run and follower) in the messages.
    """

    def __init__(self, loop: ClosedLoop, dt: float, where: Callable[[int], str]):
        self.dt, self.where = dt, where
        self.nonlinear_rows = np.arange(loop.n_lin, loop.rows)

    def finite(self, X: np.ndarray, k: int) -> None:
        if not np.all(np.isfinite(X)):
            i = int(np.flatnonzero(~np.isfinite(X).all(axis=(1, 2)))[0])
            raise SimulationError(f"{self.where(i)}: the state became non-finite at t = {k * self.dt:.3f} s "
                                  "(the closed loop diverged)")

    def pitch(self, X: np.ndarray, k: int) -> None:
        if not self.nonlinear_rows.size:
            return
        c = np.abs(np.cos(X[self.nonlinear_rows, 3, 0]))
        if not c.min() >= COS_THETA_MIN:  # also true for NaN: tell divergence from the singularity
            self.finite(X, k)
            i = int(self.nonlinear_rows[np.argmin(c)])
            raise SimulationError(
                f"{self.where(i)}: pitch reached {np.degrees(X[i, 3, 0]):.1f}° at t = {k * self.dt:.3f} s "
                f"(|cos θ| < {COS_THETA_MIN}): the feedback linearisation is singular at ±90°; "
                "reduce the pitch disturbance or the gains"
            )
