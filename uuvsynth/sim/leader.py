"""sim — the leader (51)–(52): the one place that knows how the leader moves.

Every other piece of the simulator (the laws' leader terms, the network's leader packets, the
records' errors) asks :class:`Leader` for ``p_0(t)``, ``v_0(t)`` and ``a_0(t)``; a manoeuvring
leader is a change of this class alone. Exact propagation (:class:`uuvsynth.sim.integrate.ExactLinear`)
carries ``p_0`` between events as a ramp and so assumes the constant velocity below.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.scenario import LeaderSettings


@dataclass(frozen=True)
class Leader:
    """The leader's output ``p_0(t) = start + velocity · t`` ([x, y, z, θ, ψ]), each shape (5,).

    ``t`` is a time (s), or an array of times with a trailing axis of length 1 (shape ``(S, 1)``),
    which gives values of shape ``(S, 5)``.
    """

    start: np.ndarray  # (5,) m, rad
    velocity: np.ndarray  # (5,) m/s, rad/s

    @classmethod
    def of(cls, settings: LeaderSettings) -> Leader:
        return cls(np.array(settings.start, dtype=float), np.array(settings.velocity, dtype=float))

    def p(self, t) -> np.ndarray:
        """Output ``p_0(t)`` (m, rad)."""
        return self.start + self.velocity * t

    def v(self, t) -> np.ndarray:
        """Rate ``ṗ_0(t)`` (m/s, rad/s)."""
        return np.ones(np.shape(t)[:-1] + (1,)) * self.velocity if np.ndim(t) else self.velocity.copy()

    def a(self, t) -> np.ndarray:
        """Acceleration ``p̈_0(t)`` (m/s², rad/s²): zero for a constant velocity."""
        return np.zeros(np.shape(t)[:-1] + self.velocity.shape) if np.ndim(t) else np.zeros_like(self.velocity)
