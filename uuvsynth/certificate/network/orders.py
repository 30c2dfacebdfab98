"""certificate.network — every admissible order on the network: the any-order bounds on lifted piece maps.

With ``order: any`` there is no period to lift. But when every dwell is a whole number of the
network's *event period* (the least common multiple of the sampling and broadcast periods on the
``dt`` grid), every piece of every admissible signal starts at the same phase of the events: the
lifted map of a piece — mode σ held for τ, the events of τ carried out by the one interpreter on the
loop's state and the samples in flight (:class:`~uuvsynth.certificate.network.period.PeriodMap`) —
depends on ``(σ, τ)`` alone, and the loop's state after any admissible signal is the product of its
pieces' maps. The bounds of :mod:`uuvsynth.certificate.anyorder` then apply to those maps as they
do to the idealised error systems: ``lower`` from an admissible periodic signal (its cyclic
schedule's network certificate is that ρ), ``upper`` from path-complete Lyapunov functions
re-checked in NumPy.

Out of reach, and said in words (the gains are then not certified for the network, and the
idealised verdict is never shown in its place): a dwell interval (a piece ending between two events
moves the event pattern of the next), a dwell that is not a whole number of event periods, a lifted
state above ``DENSE_LIFTED`` (the maps are formed densely) — and the upper bound stops at
``anyorder.DIMENSION_LIMIT`` states, leaving it open.
"""

from __future__ import annotations

import numpy as np

from ...graph.signals import admissible
from ...lmi.channel import Gains
from ..anyorder import Bound, System, bound
from ..events import grid_steps
from .period import DENSE_LIFTED, PeriodMap, certified_period, loop_model, window_of

SYSTEMS = (("deso", "network, law (57)"), ("baseline", "network, comparison law (101)"))


def out_of_reach(topology, settings) -> str | None:
    """Why the any-order bounds cannot be lifted onto this network (None: they can)."""
    sched, dt = topology.schedule, settings.dt
    if sched.dwell_range:
        return ("a dwell interval on a sampled network (a piece ending between two events moves the events of the "
                "next): give the dwells as values on the event grid")
    events = certified_period(topology, settings)  # order any: the events' period alone
    for d in sched.dwell:
        if grid_steps(d, dt, f"dwell {d:g} s of schedule.dwell") % events:
            return (f"the dwell {d:g} s is not a whole number of the network's event period ({events * dt:g} s): "
                    "each piece would start at another phase of the sampling")
    return None


def piece_maps(topology, graphs, gains: Gains, settings, automaton, law: str) -> list[np.ndarray] | str:
    """The lifted map of each letter's piece (its mode held for its dwell), or why not (too many states)."""
    model = loop_model(graphs, gains, law, settings)
    out = []
    for letter in automaton.letters:
        steps = grid_steps(letter.dwell, settings.dt, f"dwell {letter.dwell:g} s of schedule.dwell")
        op = PeriodMap(model, window_of(topology, settings.sensing, settings.comms, settings.dt, steps,
                                        mode=letter.mode), settings.dt)
        if op.size > DENSE_LIFTED:
            return f"a lifted state of {op.size:,} (above the {DENSE_LIFTED:,} formed densely)"
        out.append(op(np.eye(op.size)))
    return out


def every_order(topology, graphs, gains: Gains, settings, budget: float) -> dict[str, Bound] | str:
    """The any-order bounds of (57) and of (101) on the network of ``settings``, or why they are out of reach."""
    why = out_of_reach(topology, settings)
    if why is not None:
        return why
    automaton = admissible(graphs, topology.schedule)
    bounds = {}
    for law, name in SYSTEMS:
        maps = piece_maps(topology, graphs, gains, settings, automaton, law)
        if isinstance(maps, str):
            return maps
        bounds[law] = bound(System(automaton, [([None] * len(maps), maps)]), name, budget,
                            names=tuple(g.name for g in graphs))
    return bounds
