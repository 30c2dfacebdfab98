"""lmi — the closed-loop laws of one output channel, defined once: the DESO (55)–(56) with (57), and (101).

A law is written on *signals*. For follower ``i`` in one channel:

* its own components ``x_i = [p, v, p̂, v̂, d̂]`` (the plant's output and rate, the DESO's estimates);
* the sensed relative position ``y_i = Σ_j a_ij (p_i − p_j) + b_i (p_i − p_0)`` (56);
* the relative sums of what the law's packets carry, ``r(q)_i = Σ_j a_ij (q_i − q_j) + b_i (q_i − q_0)``:
  ``q = p̂, v̂`` under (57), ``q = p, v`` under (101) (:attr:`Law.sent`).

The functions below take those signals and return the law's input ``u`` and the observer's rates
with nothing but sums, differences and products by the gains, so the one definition evaluates on
arrays of states (the simulator's right-hand side, :mod:`uuvsynth.sim.closedloop`), on rows of
coefficients (:func:`coefficients`: the exact propagation's blocks) and on matrices over a lifted
state (the network certificate's generator, :mod:`uuvsynth.certificate.network.model`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .channel import Gains


@dataclass(frozen=True)
class Law:
    """What a law reads and does, per channel (module docstring).

    Attributes
    ----------
    name : {"deso", "baseline"}
        (55)–(57), or the comparison law (101).
    sent : tuple of int
        The components of ``x_i`` a broadcast carries: position and velocity.
    sensed_position : bool
        Whether the input feeds back the sensed ``y`` (101) rather than the relative estimate ``r(p̂)`` (57).
    compensates : bool
        Whether the input cancels the estimated disturbance ``d̂`` (57).
    observer : bool
        Whether the DESO (55)–(56) runs; without it the estimates are held.
    """

    name: str
    sent: tuple[int, int]
    sensed_position: bool
    compensates: bool
    observer: bool

    def gain(self, gains: Gains) -> np.ndarray:
        """The law's ``K_s`` (2,)."""
        return gains.K_s if self.compensates else gains.baseline_K_s

    def input(self, K_s, y, r_p, r_v, d_hat, offset=None):
        """``u`` of (57) or (101) from the signals; ``offset`` is the formation term ``(H r)_i``, if any."""
        e_p = y if self.sensed_position else r_p
        if offset is not None:
            e_p = e_p - offset
        return command(K_s, e_p, r_v, d_hat if self.compensates else None)


DESO = Law("deso", sent=(2, 3), sensed_position=False, compensates=True, observer=True)
BASELINE = Law("baseline", sent=(0, 1), sensed_position=True, compensates=False, observer=False)
LAWS = {law.name: law for law in (DESO, BASELINE)}


def command(K_s, e_p, e_v, compensation=None):
    """``u = k1 e_p + k2 e_v`` less the ``compensation`` (57: ``d̂``; 101: none) (SPEC A5).

    ``K_s`` is a pair ``(k1, k2)`` of numbers, or of per-row columns when laws are stacked."""
    k1, k2 = K_s
    u = k1 * e_p + k2 * e_v
    return u if compensation is None else u - compensation


def innovation(r_p_hat, y):
    """``ζ = r(p̂) − y`` (56): relative estimates against relative measurements."""
    return r_p_hat - y


def observer_rates(L_s, v_hat, d_hat, u, zeta):
    """``(p̂̇, v̂̇, d̂̇)`` of the DESO (55): ``x̂̇ = A x̂ + B u − L ζ`` per channel."""
    l1, l2, l3 = L_s
    return v_hat - l1 * zeta, d_hat + u - l2 * zeta, -l3 * zeta


def coefficients(law: Law, gains: Gains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A0, A1, e_u)`` of a double-integrator row (49) under an ideal network, each per channel.

    On the components ``x = [p, v, p̂, v̂, d̂]``,
    ``ẋ_i = A0 x_i + A1 Σ_j h_ij x_j + e_u f_u + e_d d_i``, where ``f_u`` is the input's known part
    (the leader and the formation offsets: ``−k1 ((H r)_i + b_i p_0) − k2 b_i v_0``) and ``e_d`` the
    velocity row (49). The law is evaluated on coefficient rows ``[own (5) | coupled (5) | known (1)]``:
    own component ``c`` is ``e_c`` in the first part, ``Σ_j h_ij x_jc`` is ``e_c`` in the second, and
    the known part of ``u`` is the last entry. (55)–(57) hold the rows of (101)'s estimates at zero.
    """
    own, coupled = np.eye(5, 11), np.eye(5, 11, 5)
    known = np.eye(1, 11, 10)[0]
    y = coupled[0]  # Σ_j h_ij p_j: the sensed sum, its leader term known
    u = law.input(law.gain(gains), y, coupled[law.sent[0]], coupled[law.sent[1]], own[4]) + known
    rows = [own[1], u]  # ṗ = v, v̇ = u (49)
    if law.observer:
        rows += observer_rates(gains.L_s, own[3], own[4], u, innovation(coupled[2], y))
    else:
        rows += [np.zeros(11)] * 3
    rates = np.array(rows)
    return rates[:, :5], rates[:, 5:10], rates[:, 10]
