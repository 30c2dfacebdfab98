"""sim — the event grid: every instant on ``verify.dt``'s grid where the integrator must land.

Everything that changes the right-hand side discontinuously is an *event* — mode switches,
disturbance steps, sensing samples and packet deliveries (:mod:`uuvsynth.certificate.events`) —
and so is every record instant. Between two events the right-hand side is smooth, and the
stepper (:mod:`uuvsynth.sim.stepper`) crosses the interval. The grid is computed once, as arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EventGrid:
    """The events of a run of ``n_steps`` grid steps, and what happens at each.

    Attributes
    ----------
    n_steps : int
    dt : float
        Grid step (s).
    modes : ndarray of int, shape (n_steps,)
        Active mode of each grid step.
    samples : ndarray of int, shape (S,)
        Record instants: every ``record_every`` steps, and the last one.
    events : ndarray of int, shape (E,)
        Sorted grid indices of every event (records, switches, steps, network instants, the end).
    is_sample, is_network, is_step : ndarray of bool, shape (n_steps + 1,)
        Whether index k records, may change a held network input, or switches a disturbance step on.
    updates : ndarray of int
        Events before the end where the right-hand side's segment may change: 0, network instants,
        mode switches, disturbance steps. Between two of them it is constant.
    """

    n_steps: int
    dt: float
    modes: np.ndarray
    samples: np.ndarray
    events: np.ndarray
    is_sample: np.ndarray
    is_network: np.ndarray
    is_step: np.ndarray
    updates: np.ndarray

    @classmethod
    def of(cls, n_steps: int, dt: float, record_every: int, modes: np.ndarray, step_at,
           network_events: np.ndarray | None) -> EventGrid:
        """The grid from the mode signal, the disturbance's step indices and the network's instants."""
        samples = np.arange(0, n_steps + 1, record_every)
        if samples[-1] != n_steps:
            samples = np.r_[samples, n_steps]
        switches = np.flatnonzero(np.diff(modes)) + 1
        net = np.zeros(0, dtype=np.int64) if network_events is None else network_events
        steps = np.array(sorted(step_at), dtype=np.int64)
        events = np.unique(np.concatenate([samples, switches, steps, net, [n_steps]]).astype(np.int64))
        is_sample, is_network, is_step = (_flags(n_steps, where) for where in (samples, net, steps))
        first = _flags(n_steps, np.r_[0, switches])  # the start, and every switch of the mode
        may_change = (first | is_network | is_step)[events] & (events < n_steps)
        return cls(n_steps, dt, modes, samples, events, is_sample, is_network, is_step, events[may_change])

    def spans(self):
        """``(events of the span, whether it is the last)`` from each update to the next (or the end)."""
        bounds = np.r_[self.updates, self.n_steps]
        lo = np.searchsorted(self.events, bounds)
        for a, b in zip(lo[:-1], lo[1:]):
            yield self.events[a:b + 1], self.events[b] == self.n_steps

    @property
    def record_times(self) -> np.ndarray:
        """Times of the records (s), shape (S,)."""
        return self.samples * self.dt

    @property
    def record_modes(self) -> np.ndarray:
        """Active mode at each record, shape (S,) (the last step's at the end)."""
        return self.modes[np.minimum(self.samples, self.n_steps - 1)]


def _flags(n_steps: int, where: np.ndarray) -> np.ndarray:
    """Boolean over the grid indices 0…n_steps, true at ``where``."""
    flag = np.zeros(n_steps + 1, dtype=bool)
    flag[where] = True
    return flag
