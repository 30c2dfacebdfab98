"""The event model's one interpreter (uuvsynth.certificate.events.Interpreter): what it does at each
action, on a toy medium written from the model's statement, and that the simulator, the lifted
period map and the second-moment map all act through it."""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from uuvsynth.certificate import events
from uuvsynth.certificate.events import COMMS, SENSING, Events, Interpreter, Timing
from uuvsynth.certificate.network import law_radius, mean_square_radius
from uuvsynth.io.config import load_topology
from uuvsynth.sim.simulation import Run, simulate_runs
from uuvsynth.study.design import design

from helpers import CONFIGS


class Log:
    """A medium that samples the grid index and records every call."""

    def __init__(self):
        self.queues, self.calls = {}, []

    def sample(self, signal, k):
        self.calls.append(("sample", signal, k))
        return (signal, k)

    def deliver(self, signal, value, age, k):
        self.calls.append(("deliver", signal, value, round(age, 12), k))

    def hold(self, signal, value):
        self.calls.append(("hold", signal, value))


def test_samples_fly_first_in_first_out_and_the_first_is_held_at_once():
    """Sensing every 4 steps delivered 6 later, comms every 5 delivered 0 later (at once), dt = 0.01 s:
    samples arrive in the order taken, each ``lag · dt`` old; before the first delivery the receivers
    hold the first sample (the start-up hold, sensing only: comms deliver at once); at one index
    sensing acts before comms and a sample before its delivery."""
    ev = Events(Timing(np.arange(0, 21, 4), 6), Timing(np.arange(0, 21, 5), 0), 20)
    medium = Log()
    run = Interpreter(ev, medium, 0.01)
    changed = [k for k in range(21) if run.at(k)]
    sensing = [c for c in medium.calls if c[1] == SENSING]
    assert sensing[:2] == [("sample", SENSING, 0), ("hold", SENSING, (SENSING, 0))]
    delivered = [c for c in sensing if c[0] == "deliver"]
    assert [c[2] for c in delivered] == [(SENSING, k) for k in (0, 4, 8, 12)]  # in order, each 6 steps later
    assert [c[4] for c in delivered] == [6, 10, 14, 18] and {c[3] for c in delivered} == {0.06}
    comms = [c for c in medium.calls if c[1] == COMMS]
    assert comms[:3] == [("sample", COMMS, 0), ("hold", COMMS, (COMMS, 0)), ("deliver", COMMS, (COMMS, 0), 0.0, 0)]
    at_20 = [c for c in medium.calls if c[-1] == 20 or c[-1] == (COMMS, 20) or c[-1] == (SENSING, 20)]
    assert [c[:2] for c in at_20] == [("sample", SENSING), ("sample", COMMS), ("deliver", COMMS)]
    assert changed == sorted(set([0] + [6, 10, 14, 18] + list(range(0, 21, 5))))


def test_a_running_window_has_no_start_up_hold():
    """A window from index 8 of samples every 4 steps delivered 6 later starts with the sample of 4 in
    flight: it is delivered first, at 10, then the window's own sample of 8, at 14; nothing is held at once."""
    ev = Events(Timing(np.arange(0, 17, 4), 6), None, 16)
    medium = Log()
    medium.queues = {SENSING: deque([("in flight", 4)])}
    run = Interpreter(ev, medium, 1.0, running=True)
    for k in range(8, 17):
        run.at(k)
    assert not any(c[0] == "hold" for c in medium.calls)
    assert [(c[2], c[4]) for c in medium.calls if c[0] == "deliver"] == [(("in flight", 4), 10), ((SENSING, 8), 14)]


def test_simulator_and_certificates_act_through_the_one_interpreter(monkeypatch):
    """Every action of the realistic network — in the simulator, the lifted period map and the
    second-moment map under loss — is carried out by Interpreter.act, each on its own medium."""
    top = load_topology(CONFIGS / "paper_switching_realistic.yaml")
    d = design(replace(top, design=replace(top.design, for_network=False, paper_strict=True, gamma=0.01)))
    media = set()
    act = Interpreter.act

    def spy(self, actions, k):
        if actions:
            media.add(type(self.medium).__name__)
        return act(self, actions, k)

    monkeypatch.setattr(events.Interpreter, "act", spy)
    s = replace(top.verify, duration=1.0, actuators=replace(top.verify.actuators, preset=None))
    simulate_runs(top, d.analysis.graphs, d.gains, [Run("linear", "deso")], settings=s, record=False)
    assert media == {"Network"}
    law_radius(top, d.analysis.graphs, d.gains, top.verify)
    assert media == {"Network", "Columns"}
    mean_square_radius(top, d.analysis.graphs, d.gains)
    assert media == {"Network", "Columns", "_Cuts"}
