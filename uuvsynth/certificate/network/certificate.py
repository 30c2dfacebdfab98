"""certificate.network — the network certificate: is the linear closed loop stable on the network ``verify`` flies?

The file's ``verify.sensing`` and ``verify.comms`` turn the loop into a sampled-data, delayed one.
Its linear model — the double integrator (49), the DESO (55)–(56) and the law (57), or the
comparison law (101) — is periodic over the *hyper-period*: the least common multiple of the
schedule's cycle and the periods of the sampling and broadcast instants, all on verify's ``dt``
grid. This module computes the spectral radius ρ_net of its transition over one hyper-period; the
loop is stable iff ρ_net < 1, exactly (noise enters additively and does not change it; saturation
is outside a linear certificate).

The instants, the rounding of latency and delay to whole steps, the order of the actions at one
index, the held quantities and their combination by the mode active when they are used come
from :mod:`uuvsynth.certificate.events` — the very event model :class:`uuvsynth.sim.impairments.Network`
simulates. The state, for one output channel (channels are identical and decouple), relative to a
leader at rest at the origin with zero formation offsets (the leader's motion and the
disturbance are exogenous inputs and do not change stability):

* every follower's ``p, v`` and, under (57), its DESO ``p̂, v̂, d̂`` (each vehicle's own estimate is
  current);
* the held sensed positions (N) — the sensed sum is ``W_σ M p_s = H_σ p_s`` with the active mode's
  link weights ``W_σ`` and the links' measurement map ``M`` (:class:`uuvsynth.certificate.events.Links`);
* the held received packets ``[p̂, v̂]`` (``[p, v]`` under (101)), combined as ``W_σ S q``; with
  timestamped packets (``verify.comms.extrapolate``) the held positions are predicted, ``q̇_p = q_v``,
  from ``q_p + q_v · delay`` at delivery;
* the samples in flight, oldest first.

Between two events this is an LTI system with held inputs; at an event the samples move. The
period map is applied to blocks of vectors: to the identity (dense ρ by ``eigvals``) for lifted
states up to ``DENSE_LIFTED``, to single vectors for ARPACK above it, within a time budget ``BUDGET``.

The pieces, one module each: the linear model of one channel (:mod:`~.model`), one hyper-period's
lifted map and its radius (:mod:`~.period`), the margins of each impairment (:mod:`~.margins`), the
error the sensing noise causes (:mod:`~.noise`) and mean-square stability under packet loss
(:mod:`~.loss`). This module assembles the certificate; the package's ``__init__`` is the door the
other stages use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...lmi.channel import Gains
from ..radius import Radius
from .loss import mean_square_radius
from .noise import predicted_noise
from .orders import every_order
from .period import BUDGET, certified_period, law_radius

NOTE_NOISE = "sensing noise enters the linear loop additively: it does not change ρ_net"
NOTE_SATURATION = "actuator saturation lies outside a linear certificate (verify checks it)"
NOTE_ANY = ("every admissible order: packet loss, the predicted noise error and the margins are not computed "
            "(`uuvsynth verify` flies random admissible signals and the worst one found)")
ORDER_BUDGET = 60.0  # s for each law's any-order bounds on the network


@dataclass(frozen=True)
class NetworkCertificate:
    """The network certificate of gains for the file's network.

    Attributes
    ----------
    deso, baseline : Radius
        Of (55)–(57) and of (101).
    period : float
        Hyper-period (s); ρ is per this time.
    steps : int
        Hyper-period in steps of ``dt``.
    network : str
        What was certified, e.g. ``sensing 10 Hz, latency 0.1 s; comms 5 Hz, delay 0.2 s``.
    loss : float
        The per-packet loss probability declared (ρ_net is without loss).
    mean_square_rho : float or None
        Under the per-packet Bernoulli loss (None: no loss, or not computed).
    margins, predicted : dict or None
    notes : tuple of str
    every_order : dict of str to Bound, or None
        ``order: any``: the worst growth rate of (57) (``deso``) and of (101) (``baseline``) over every
        admissible signal on this network (:mod:`~.orders`); ``deso`` and ``baseline`` then say why
        there is no ρ, and the verdict is ``every_order``'s.
    """

    deso: Radius
    baseline: Radius
    period: float
    steps: int
    network: str
    loss: float = 0.0
    mean_square_rho: float | None = None
    margins: dict | None = None
    predicted: dict | None = None
    notes: tuple[str, ...] = (NOTE_NOISE, NOTE_SATURATION)
    every_order: dict | None = None

    @property
    def certified(self) -> bool:
        if self.every_order is not None:
            return self.every_order["deso"].verdict == "certified"
        return bool(self.deso.stable)

    @property
    def rate(self) -> float | None:
        """``ln ρ / period`` (1/s) of the DESO loop."""
        return None if not self.deso.rho else float(np.log(self.deso.rho) / self.period)

    @property
    def reason(self) -> str | None:
        """Why it is not certified (None when it is)."""
        if self.certified:
            return None
        if self.every_order is not None:
            b = self.every_order["deso"]
            return (f"network certificate, every admissible order: the worst growth rate of the DESO loop is in "
                    f"[{b.lower:.4g}, {b.upper_text}] 1/s — {b.verdict} on this network ({self.network})")
        if self.period == 0:  # order any, out of reach: there is no ρ, only why
            return f"network certificate, every admissible order: {self.deso.why} ({self.network})"
        if self.deso.rho is None:
            return f"network certificate undecided: ρ_net {self.deso.unresolved()}"
        if self.deso.bound is not None:
            return (f"network certificate: ρ_net ≥ {self.deso.bound:.6g} over {self.period:g} s (a verified "
                    f"eigenpair) — the DESO loop diverges on this network ({self.network})")
        return (f"network certificate: ρ_net = {self.deso.rho:.6g} over {self.period:g} s does not meet the limit "
                f"{self.deso.limit:.6g} — the DESO loop diverges on this network ({self.network})")


def describe(sensing, comms) -> str:
    """The network in words, e.g. ``sensing 10 Hz, latency 0.1 s; comms 5 Hz, delay 0.2 s`` (noise and loss,
    which do not enter ρ_net, are left out)."""
    parts = []
    for name, s, lag_name, lag in (("sensing", sensing, "latency", sensing.latency),
                                   ("comms", comms, "delay", comms.delay)):
        if s.ideal:
            continue
        words = [("continuous" if s.rate is None else f"{s.rate:g} Hz")]
        if lag:
            words.append(f"{lag_name} {lag:g} s")
        if name == "comms" and comms.extrapolate:
            words.append("timestamped")
        parts.append(f"{name} " + ", ".join(words))
    return "; ".join(parts)


def network_certificate(topology, graphs, gains: Gains, settings=None, *, budget: float = BUDGET,
                        laws=("deso", "baseline")) -> NetworkCertificate | None:
    """ρ_net of the DESO law and of (101) on the network of ``settings`` (default: the file's).

    Parameters
    ----------
    topology : Topology
    graphs : tuple of Graph
        The modes' graph matrices.
    gains : Gains
    settings : VerifySettings, optional
        The network (``sensing``, ``comms``) and the grid ``dt``; the file's ``verify:`` by default.
    budget : float
        Seconds each matrix-free radius may take (s).
    laws : tuple of str
        Which laws to certify (the other is reported as not computed).

    Returns
    -------
    NetworkCertificate or None
        None when the network is ideal (nothing to certify beyond the idealised certificate).

    Raises
    ------
    ConfigError
        The hyper-period exceeds ``HYPERPERIOD_LIMIT`` steps.
    """
    s = settings or topology.verify
    if s.ideal_network:
        return None
    if topology.schedule is not None and topology.schedule.order == "any":
        return _every_order(topology, graphs, gains, s)
    radii = {law: law_radius(topology, graphs, gains, s, law, budget=budget) if law in laws else
             Radius(None, why="not computed") for law in ("deso", "baseline")}
    period = certified_period(topology, s)
    stable = radii["deso"].stable  # a loop that diverges without noise or loss needs neither
    predicted = predicted_noise(topology, graphs, gains, s) if stable else None
    mean_square = mean_square_radius(topology, graphs, gains, s) if stable else None
    return NetworkCertificate(radii["deso"], radii["baseline"], period * s.dt, period, describe(s.sensing, s.comms),
                              s.comms.loss, mean_square_rho=mean_square, predicted=predicted)


def _every_order(topology, graphs, gains: Gains, s) -> NetworkCertificate:
    """``order: any``: the any-order bounds on the network's lifted piece maps, or why they are out of reach."""
    bounds = every_order(topology, graphs, gains, s, ORDER_BUDGET)
    notes = (NOTE_NOISE, NOTE_SATURATION, NOTE_ANY)
    if isinstance(bounds, str):
        why = Radius(None, why=f"out of reach of the bounds: {bounds}")
        return NetworkCertificate(why, why, 0.0, 0, describe(s.sensing, s.comms), s.comms.loss, notes=notes)
    none = Radius(None, why="every admissible order: no period, see the any-order bounds")
    return NetworkCertificate(none, none, 0.0, 0, describe(s.sensing, s.comms), s.comms.loss, notes=notes,
                              every_order=bounds)
