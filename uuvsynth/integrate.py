"""Stage 10a — time integration of the closed loop between events.

Events (mode switches, disturbance steps, sensing and packet instants, records) lie on the grid of
``verify.dt``; between two of them the right-hand side is smooth, and the integrator steps across
with classical RK4, landing exactly on every event.

Step size. ``rk4`` steps by ``dt`` (the reference). ``auto`` (default) steps by the largest whole
multiple of ``dt`` that is at most the record interval and ``STABILITY / μ``, where ``μ`` is the
largest modulus of the closed loop's eigenvalues — the observer blocks ``A_s − λ L_s C_s`` and
the controller blocks ``A_0s + λ B_0s K_s`` at every mode's largest λ (the fastest poles), and
the actuators' lag ``1/T`` — which the certificate already knows. On ``[−2, 0]`` RK4's
amplification ``R(hμ)`` is at most 1/3 in modulus, so every fast transient is damped within a
few steps, while the slow modes that decide the metrics (``|hμ| ≪ 1``) are accurate to
``O((hμ)⁵)`` per step. The step of the slowest dynamics is not the point: the fast observer
poles are, and they are known in advance, so the step never has to be found by trial.

Error estimate. Each RK4 step is paired with the embedded third-order solution
``y + h (k1/6 + k2/3 + k3/3 + k5/6)``, ``k5 = f(t + h, y_new)`` — the next step's first stage, so
the estimate ``h/6 · |k5 − k4|`` costs no evaluation. It bounds the local error of the third-order
solution, hence (more than) that of RK4's, and is reported with the run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

STABILITY = 2.0  # |h μ| at most this: RK4 damps every closed-loop mode by 3× or more per step


def rk4(f: Callable, t: float, X: np.ndarray, h: float, k1: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One classical Runge–Kutta step of ``X' = f(t, X)``; returns the new state and the last stage.

    ``k1`` may be passed when ``f(t, X)`` is known already (a record just evaluated it).
    """
    if k1 is None:
        k1 = f(t, X)
    k2 = f(t + h / 2, X + (h / 2) * k1)
    k3 = f(t + h / 2, X + (h / 2) * k2)
    k4 = f(t + h, X + h * k3)
    return X + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4), k4


def fastest_rate(L_s: np.ndarray, K_s: np.ndarray, baseline_K_s: np.ndarray, lambda_max,
                 time_constant: np.ndarray | None = None) -> float:
    """Largest modulus ``μ`` (1/s) of the closed-loop eigenvalues over the modes' largest λ."""
    lam = np.asarray([x for x in lambda_max if x > 0] or [0.0], dtype=float)
    l1, l2, l3 = L_s
    cubic = np.stack([np.ones_like(lam), lam * l1, lam * l2, lam * l3], axis=1)  # det(sI − A_s + λ L_s C_s)
    polys = [cubic] + [np.stack([np.ones_like(lam), -lam * k[1], -lam * k[0]], axis=1) for k in (K_s, baseline_K_s)]
    mu = max(float(np.max(np.abs(np.roots(c)))) if np.any(c[1:]) else 0.0 for P in polys for c in P)
    if time_constant is not None:
        mu = max(mu, float(1.0 / np.min(time_constant)))
    return mu


@dataclass(frozen=True)
class StepPlan:
    """What the integrator does: ``multiple`` steps of ``dt`` per RK4 step (at most)."""

    method: str
    dt: float
    multiple: int
    fastest_rate: float

    @property
    def h(self) -> float:
        return self.multiple * self.dt

    @property
    def stiffness(self) -> float:
        """``|h μ|`` of the fastest closed-loop mode."""
        return self.h * self.fastest_rate


def plan(method: str, dt: float, record_every: int, mu: float) -> StepPlan:
    """The step of ``method`` for grid ``dt``, records every ``record_every`` steps, fastest rate μ."""
    if method == "rk4" or mu <= 0:
        multiple = 1 if method == "rk4" else record_every
    else:
        multiple = int(max(1, min(record_every, np.floor(STABILITY / (mu * dt) + 1e-9))))
    return StepPlan(method, dt, multiple, mu)
