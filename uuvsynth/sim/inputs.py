"""sim — the scenario's inputs: the disturbance ``d_i(t)`` and the seeded initial state.

Both are plain data realised from ``verify:`` (:mod:`uuvsynth.io.scenario`) before the loop runs:
the right-hand side reads the disturbance's sines, and the step parts enter at grid events.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.scenario import DisturbanceTerm, LeaderSettings, StartSettings, VerifySettings
from ..io.yamlio import N_DOF


@dataclass(frozen=True)
class Disturbance:
    """Lumped output-space disturbance ``d_i(t)`` (m/s², rad/s²) as constant, step and sine parts.

    ``d(t) = constant + Σ_{t_s ≤ t_left} step + Σ a sin(ω t + φ)``, each part (N, 5); step parts
    switch on at the start of the grid step containing ``t_s`` (``t_left``). :meth:`base` holds the
    first two per segment; :meth:`uuvsynth.sim.closedloop.ClosedLoop._disturbance` adds the sines.
    """

    constant: np.ndarray
    steps: tuple[tuple[float, np.ndarray], ...] = ()
    sines: tuple[tuple[float, float, np.ndarray], ...] = ()

    def base(self, t_left: float) -> np.ndarray:
        """Constant and step parts, which stay fixed between two grid events."""
        d = self.constant.copy()
        for t_s, a in self.steps:
            if t_left >= t_s:
                d += a
        return d

    @property
    def step_times(self) -> tuple[float, ...]:
        return tuple(t for t, _ in self.steps)


def paper_disturbance(n: int) -> Disturbance:
    """Profile (98) of SPEC B4: ``s_i c_1`` before 15 s, ``s_i c_2`` after, plus a slow sine."""
    s = 1.0 + 0.25 * np.arange(n)[:, None]  # s_i = 1 + 0.25 (i − 1)
    c1 = np.array([0.20, 0.15, 0.10, 0.02, 0.02])
    c2 = np.array([-0.10, 0.25, -0.15, -0.03, 0.03])
    sine = 0.05 * np.array([1.0, 1.0, 1.0, 0.2, 0.2])
    return Disturbance(constant=s * c1, steps=((15.0, s * (c2 - c1)),), sines=((0.5, 0.0, np.tile(sine, (n, 1))),))


def custom_disturbance(terms: tuple[DisturbanceTerm, ...], n: int) -> Disturbance:
    """Sum of the YAML terms of ``verify.disturbance`` (constant, step, sinusoid)."""
    constant, steps, sines = np.zeros((n, N_DOF)), [], []
    for term in terms:
        a = np.zeros((n, N_DOF))
        rows = slice(None) if term.followers is None else list(term.followers)
        a[rows] = term.value
        if term.kind == "constant":
            constant += a
        elif term.kind == "step":
            steps.append((term.time, a))
        else:
            sines.append((term.frequency, term.phase, a))
    return Disturbance(constant, tuple(steps), tuple(sines))


def disturbance_for(settings: VerifySettings, n: int) -> Disturbance:
    if settings.disturbance == "paper":
        return paper_disturbance(n)
    if settings.disturbance == "none":
        return Disturbance(np.zeros((n, N_DOF)))
    return custom_disturbance(settings.disturbance, n)


@dataclass(frozen=True)
class InitialState:
    """Follower outputs at t = 0 (SPEC B4): positions uniform within ``±spread`` of each follower's
    slot ``p_0(0) + r_i`` (default ``[0, 10]³`` m with zero offsets), ``θ = 0``, ``ψ`` within
    ``±yaw`` of the leader's heading; everything else at rest."""

    p: np.ndarray  # (N, 5)

    @classmethod
    def default(cls, n: int, seed: int, start: StartSettings = StartSettings(),
                leader: LeaderSettings = LeaderSettings(), offsets: np.ndarray | None = None) -> "InitialState":
        rng = np.random.default_rng(seed)
        centre = np.asarray(leader.start[:3]) + (0.0 if offsets is None else np.asarray(offsets)[:, :3])
        p = np.zeros((n, N_DOF))
        p[:, :3] = rng.uniform(centre - start.spread, centre + start.spread, size=(n, 3))
        p[:, 4] = leader.start[4] + rng.uniform(-start.yaw, start.yaw, size=n)
        return cls(p)

