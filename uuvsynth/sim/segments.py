"""sim — one segment of a run: from one update of the right-hand side to the next, with its records.

Between two instants where the segment may change (a network event, a mode switch, a disturbance
step) the mode, the step terms and the held network inputs are constant. :meth:`Walker.stepwise`
crosses such a span step by step, recording at each record instant; :meth:`Walker.batched` does the
same for a linear-only loop under exact propagation with arrays: it propagates the span from its
start to all its instants at once (:meth:`~uuvsynth.sim.integrate.ExactLinear.advance_span`: the same
exact transition as the steps, to rounding), then evaluates the right-hand side, the limit checks
and the records at all of them (elementwise operations with a leading time axis). Without an input
limit there is nothing to check, and the records' right-hand side waits for the recorder: it is
evaluated for many spans at once, each instant under its own segment (:meth:`Segment.stack`): per
instant and per span the exact path would otherwise spend most of its time in Python's overhead
(docs/exact-propagation.md). A span where an input limit binds, or whose state is not finite, is
re-done step by step, which falls back to RK4 or reports the breakdown as the stepwise walk does.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .closedloop import ClosedLoop, Extras, Segment
from .grid import EventGrid
from .records import Recorder
from .stepper import Guards, Stepper

BATCH_VALUES = 1 << 21  # floats of stacked states one batch may hold (16 MB): long ideal spans are cut


class Walker:
    """Crosses spans of a run, recording as it goes; ``j`` counts the records taken."""

    def __init__(self, loop: ClosedLoop, grid: EventGrid, stepper: Stepper, guards: Guards, recorder: Recorder,
                 tell: Callable[[int], None]):
        self.loop, self.grid, self.stepper, self.guards, self.recorder, self.tell = \
            loop, grid, stepper, guards, recorder, tell
        self.j = 0
        self.can_batch = stepper.propagator is not None and not loop.n_non

    def span(self, stops: np.ndarray, seg: Segment, last: bool) -> None:
        """From ``stops[0]`` to ``stops[-1]`` (grid indices of events, sorted) under ``seg``; the record
        at ``stops[-1]`` only when ``last`` (otherwise the next span takes it after its update)."""
        if not self.can_batch:
            self.stepwise(stops, seg, last)
            return
        size = max(2, BATCH_VALUES // self.stepper.X.size)
        for c in range(0, max(1, stops.size - 1), size - 1):
            part = stops[c:c + size]
            final = c + size >= stops.size
            if not self.batched(part, seg, last and final):
                self.stepwise(part, seg, last and final)

    def stepwise(self, stops: np.ndarray, seg: Segment, last: bool) -> None:
        stepper, dt, k = self.stepper, self.grid.dt, int(stops[0])
        for e in stops:
            while k < e:
                m = min(stepper.steps.multiple, e - k)
                stepper.across(k, m, seg)
                k += m
                self.guards.pitch(stepper.X, k)
                self.tell(k)
            if self.grid.is_sample[e] and (last or e != stops[-1]):
                self.guards.finite(stepper.X, e)
                stepper.k1, extras = self.loop.rates(e * dt, stepper.X, seg, full=True)
                self.recorder.add(self.j, np.array([e * dt]), stepper.X, extras)
                self.j += 1

    def batched(self, stops: np.ndarray, seg: Segment, last: bool) -> bool:
        """The span as one batch; False (nothing changed) when a limit binds or a record is not finite."""
        stepper, dt = self.stepper, self.grid.dt
        at = _instants(stops, self.stepper.steps.multiple)
        states = stepper.propagator.advance_span(int(at[0]), dt, at[1:] - at[0], stepper.X, seg.mode, seg.d_base,
                                                 seg.held)  # (instants, …), the start first
        sample = self.grid.is_sample[at]
        if not last:
            sample[-1] = False
        if stepper.fallback is None:  # nothing to check but the records: their extras come later, in bulk
            rows = _positions(sample)
            if rows is not None:
                X = states[rows]
                if not np.isfinite(X).all():  # a non-finite state stays so: the walk reports where it began
                    return False
                self._record(at[sample] * dt, X, seg=seg)
        else:
            X = states
            extras = self.loop.extras((at * dt)[:, None, None], X, seg)
            if np.any(np.abs(extras.u) > self.loop.act.accel_limit) or not np.isfinite(X).all():
                return False
            keep = _positions(sample)
            if keep is not None:
                self._record(at[sample] * dt, X[keep], _rows(extras, keep))
        stepper.X, stepper.k1, stepper.taken = states[-1].copy(), None, stepper.taken + at.size - 1
        self.tell(int(at[-1]))
        return True

    def _record(self, t: np.ndarray, X: np.ndarray, extras: Extras | None = None, seg: Segment | None = None) -> None:
        self.recorder.add(self.j, t, X, extras, seg)
        self.j += t.size


def _positions(flags: np.ndarray) -> slice | np.ndarray | None:
    """Where ``flags`` hold: a slice when consecutive (the usual case: views, no copies), None if nowhere."""
    idx = np.flatnonzero(flags)
    if idx.size == 0:
        return None
    return slice(idx[0], idx[-1] + 1) if idx[-1] - idx[0] + 1 == idx.size else idx


def _instants(stops: np.ndarray, multiple: int) -> np.ndarray:
    """The grid indices a batch reaches: ``stops[0]``, then every ``multiple`` steps from each stop
    to the next, and that stop."""
    stops = np.asarray(stops, dtype=int)
    counts = -(-(stops[1:] - stops[:-1]) // multiple)  # steps from each stop to the next
    if (counts == 1).all():
        return stops
    first = np.repeat(np.cumsum(counts) - counts, counts)
    reach = np.repeat(stops[:-1], counts) + multiple * (np.arange(counts.sum()) - first + 1)
    return np.r_[stops[0], np.minimum(reach, np.repeat(stops[1:], counts))]


def _rows(extras: Extras, keep) -> Extras:
    """The extras of the instants ``keep`` of a batch."""
    return Extras(*(None if a is None else a[keep] for a in extras.parts))
