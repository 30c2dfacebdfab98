"""certificate.network — network margins: how far each declared impairment may go with ρ_net < 1."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...lmi.channel import Gains
from .period import law_radius, loop_model

MARGIN_STEP = 0.01  # s: grid of delays, latencies and sampling periods the margins scan (snapped to dt)
MARGIN_MAX = 1.0  # s: largest delay, latency and sampling period scanned (rates down to 1 Hz)


@dataclass(frozen=True)
class Margin:
    """How far one impairment may go, every other as declared, with ρ_net < 1 at every grid point.

    Attributes
    ----------
    key : str
        The YAML key, e.g. ``verify.comms.delay``.
    value : float or None
        The margin (s for a lag, Hz for a rate); None when even the first grid point fails ("none").
    above : bool
        Every grid point passes ("> max").
    current : float or None
        The file's value (None: continuous).
    unit : str
    """

    key: str
    value: float | None
    above: bool
    current: float | None
    unit: str

    @property
    def label(self) -> str:
        if self.value is None:
            return "none"
        bound = MARGIN_MAX if self.unit == "s" else 1.0 / MARGIN_MAX
        return (f"> {bound:g}" if self.unit == "s" else f"< {bound:g}") if self.above else f"{self.value:.4g}"


def _scan(passes, grid) -> tuple[float | None, bool]:
    """Largest prefix of ``grid`` that passes: (its last value or None, whether all of it passes)."""
    last = None
    for x in grid:
        if not passes(x):
            return last, False
        last = x
    return last, True


def network_margins(topology, graphs, gains: Gains, settings=None) -> dict[str, Margin]:
    """Largest comms delay and sensing latency, smallest broadcast and sensing rates keeping ρ_net < 1.

    ρ is not monotonic in a lag on a sampled network, so a margin is the last point of the grid
    ``0, MARGIN_STEP, …, MARGIN_MAX`` (lags; sampling periods from ``MARGIN_STEP`` up, for rates)
    such that *every* point up to it is certified, every other impairment as declared. Only the
    sections the file declares are scanned.
    """
    s = settings or topology.verify
    dt = s.dt
    points = np.unique(np.round(np.arange(0.0, MARGIN_MAX + dt / 2, MARGIN_STEP) / dt).astype(int)) * dt

    model = loop_model(graphs, gains, "deso", s)  # the same flows for every point: only the instants change

    def ok(sensing, comms) -> bool:
        r = law_radius(topology, graphs, gains, replace(s, sensing=sensing, comms=comms), "deso", model=model)
        return bool(r.stable)

    out = {}
    if not s.comms.ideal:
        d, above = _scan(lambda x: ok(s.sensing, replace(s.comms, delay=float(x))), points)
        out["delay"] = Margin("verify.comms.delay", d, above, s.comms.delay, "s")
        T, above = _scan(lambda x: ok(s.sensing, replace(s.comms, rate=1.0 / x)), points[points > 0])
        out["comms_rate"] = Margin("verify.comms.rate", None if T is None else 1.0 / T, above, s.comms.rate, "Hz")
    if not s.sensing.ideal:
        d, above = _scan(lambda x: ok(replace(s.sensing, latency=float(x)), s.comms), points)
        out["latency"] = Margin("verify.sensing.latency", d, above, s.sensing.latency, "s")
        T, above = _scan(lambda x: ok(replace(s.sensing, rate=1.0 / x), s.comms), points[points > 0])
        out["sensing_rate"] = Margin("verify.sensing.rate", None if T is None else 1.0 / T, above, s.sensing.rate,
                                     "Hz")
    return out
