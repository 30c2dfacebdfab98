"""sim — the fleet's closed-loop right-hand side: plant, actuators, DESO (55)–(56), laws (57)/(101).

The laws and the observer are :mod:`uuvsynth.lmi.laws` (their one definition), evaluated here on
the stacked arrays of the fleet; what each row's law reads (the sensed or the relative estimate,
whether it cancels d̂, what its packets carry) are that module's :class:`~uuvsynth.lmi.laws.Law`
attributes, as per-row columns when laws are stacked.

The fleet state is one array shaped ``[row, channel, component]`` = ``(R·N, 5, K)``, the runs
(model × law × realisation) stacked along the vehicle axis: component 0 is the output ``p_i = η_i``,
1 the plant's velocity (``v_i`` for the double integrator (49), body rates ``ν_i`` for the 5-DOF
vehicle), 2–4 the DESO's ``p̂_i, v̂_i, d̂_i`` and, with actuator lag, 5 the applied force ``τ_i``.
Linear runs come first, then nonlinear ones, so each model is one slice of rows. Graph terms are
products with H per run (a dense product per block for small fleets, a block-diagonal CSR matrix
for large ones): no Python loop over vehicles, and each run's arithmetic is the same whatever
else is stacked with it.

The network terms of (56), (57) and (101) are either ideal (continuous, exact relative states) or
held: inputs that :mod:`uuvsynth.sim.impairments` samples, delays and loses, constant between events.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..certificate.events import predicted
from ..graph.topology import Graph
from ..lmi.channel import Gains
from ..lmi.laws import LAWS, command, innovation, observer_rates
from .actuators import Actuators
from .leader import Leader
from .models import ForceTerms, Kinematics, Plant, acceleration, feedback_linearization, linearized_input


@dataclass(frozen=True)
class Run:
    """One closed loop to simulate: a plant model, a law and (optionally) its own realisation.

    Attributes
    ----------
    model : {"linear", "nonlinear"}
        Double integrator (49) or 5-DOF vehicle.
    law : {"deso", "baseline"}
        (55)–(57) or the comparison law (101).
    seed : int or None
        Seed of the initial state and of the noise and loss streams; None: ``verify.seed``.
    uncertainty : float or None
        True C, D, g = factor × nominal (nonlinear model); None: ``verify.uncertainty``.
    """

    model: str
    law: str
    seed: int | None = None
    uncertainty: float | None = None

    @property
    def label(self) -> str:
        return f"{self.model} model, {'DESO' if self.law == 'deso' else 'baseline (101)'}"


@dataclass(frozen=True)
class Held:
    """Network inputs held between events, each ``(R·N, 5)``; None means continuous and ideal
    (stacked per instant by :meth:`Segment.stack`: ``(J, R·N, 5)``, ``t_ref`` ``(J, 1, 1)``).

    ``y = Σ_j a_ij m_ij + b_i m_i0`` from the measured relative positions (56); ``rx_p``, ``rx_v``
    are ``Σ_j a_ij q_j + b_i q_0`` over the last packets received, with ``q = p̂, v̂`` of DESO
    neighbours (``p, v`` for the comparison law) and ``q_0 = p_0, v_0`` of the leader. With
    timestamped packets (``t_ref`` set) the positions are predicted: ``rx_p + (t − t_ref) rx_v``.
    """

    y: np.ndarray | None = None
    rx_p: np.ndarray | None = None
    rx_v: np.ndarray | None = None
    t_ref: float | None = None


@dataclass(frozen=True)
class Segment:
    """What the right-hand side holds constant between two events.

    :meth:`stack` makes one Segment of several, each field with a leading axis of instants (``mode``
    (J,), ``d_base`` (J, R·N, 5), the held inputs (J, R·N, 5) and ``t_ref`` (J, 1, 1)): the
    right-hand side of a batch of instants from different segments, for records taken together.
    """

    mode: int | np.ndarray
    d_base: np.ndarray  # (R·N, 5) constant and step parts of the disturbance ((J, R·N, 5) stacked)
    held: Held | None = None

    @property
    def pattern(self) -> tuple[bool, ...]:
        """Which held inputs this segment has (segments stack only with their own pattern)."""
        h = self.held
        return (h is None,) if h is None else (False, h.y is None, h.rx_p is None, h.rx_v is None, h.t_ref is None)

    @staticmethod
    def stack(segments, counts) -> Segment:
        """``segments`` of one pattern, each repeated for its ``counts`` instants, as one Segment."""
        counts = np.asarray(counts)

        def per_instant(values) -> np.ndarray:
            return np.repeat(np.stack(values), counts, axis=0)

        def field(name: str) -> np.ndarray | None:  # one held input of every segment (None: not held)
            values = [getattr(s.held, name) for s in segments]
            return None if values[0] is None else per_instant(values)

        held = None
        if segments[0].held is not None:
            t_ref = field("t_ref")
            held = Held(field("y"), field("rx_p"), field("rx_v"), None if t_ref is None else t_ref[:, None, None])
        return Segment(np.repeat([s.mode for s in segments], counts), per_instant([s.d_base for s in segments]), held)


@dataclass(frozen=True)
class Extras:
    """Quantities besides the derivative, for records: each ``(R·N, 5)`` (``tau*`` nonlinear rows)."""

    v: np.ndarray  # earth-frame rates
    u: np.ndarray  # commanded input of (57)/(101)
    u_deso: np.ndarray  # the input the DESO integrates
    eta_ddot: np.ndarray  # output acceleration of the plant
    tau: np.ndarray | None  # demanded generalised force
    tau_applied: np.ndarray | None  # what the plant receives

    @property
    def parts(self) -> tuple:
        """The arrays in field order (for building one Extras from others)."""
        return self.v, self.u, self.u_deso, self.eta_ddot, self.tau, self.tau_applied


@dataclass(frozen=True)
class _Forces:
    """What the plant term passes on: the DESO's input, τ demanded and applied, ``J̇ν`` (vehicle rows)."""

    u_deso: np.ndarray
    tau: np.ndarray | None
    tau_applied: np.ndarray | None
    jdot_nu: np.ndarray | None


class ClosedLoop:
    """Right-hand side of stacked runs (see the module docstring).

    Parameters
    ----------
    graphs : tuple of Graph
        One per mode.
    gains : Gains
    runs : sequence of Run
        Linear runs first.
    plants : sequence of Plant
        The true vehicle of each run (used by nonlinear runs); all share their parameters.
    nominal : Plant
        The model of the feedback linearisation.
    offsets : ndarray, shape (N, 5)
        Formation offsets r_i.
    sines : sequence of (ω, φ, ndarray (N, 5))
        Sinusoidal disturbance terms.
    actuators : Actuators
    leader : Leader
    """

    def __init__(self, graphs: tuple[Graph, ...], gains: Gains, runs, plants, nominal: Plant,
                 offsets: np.ndarray, sines, actuators: Actuators, leader: Leader):
        n, R = graphs[0].n, len(runs)
        models = [r.model for r in runs]
        assert models == sorted(models), "linear runs first"  # noqa: S101 — simulate orders them
        self.n, self.R, self.rows = n, R, R * n
        self.n_lin = n * models.count("linear")
        self.n_non = self.rows - self.n_lin

        def col(per_run) -> np.ndarray:  # one value per run to a column over the stacked rows
            return np.repeat(np.asarray(per_run, dtype=float), n)[:, None]

        self.dense = graphs[0].dense
        if self.dense:
            self.H = [g.H for g in graphs]
        else:
            import scipy.sparse as sp

            self.H = [sp.block_diag([g.H] * R, format="csr") for g in graphs]
        # per mode, stacked: indexed by a mode (one segment) or by an array of modes (one per instant)
        self.b = np.stack([np.tile(g.b, R)[:, None] for g in graphs])
        self.dtilde = np.stack([np.tile(g.degree + g.b, R)[:, None] for g in graphs])  # diagonal of H
        self.offsets = np.tile(offsets, (R, 1))
        self.Hr = np.stack([self.apply(k, self.offsets) for k in range(len(graphs))])  # formation term H r
        self.sines = [(omega, phase, np.tile(a, (R, 1))) for omega, phase, a in sines]
        self.laws = tuple(LAWS[r.law] for r in runs)
        # per row, from each row's law: runs the DESO (and sends its estimates, cancels d̂), or (101)
        deso = np.array([law.observer for law in self.laws])
        self.deso = col(deso)
        self.sensed = col([law.sensed_position for law in self.laws])
        self.compensates = col([law.compensates for law in self.laws])
        self.all_deso = bool(deso.all())
        self.L_s = gains.L_s
        K = np.array([law.gain(gains) for law in self.laws])
        self.k1, self.k2 = col(K[:, 0]), col(K[:, 1])
        self.nominal = nominal
        params = plants[0].params
        assert all(p.params == params for p in plants)  # noqa: S101 — one vehicle type per simulation
        self.plant = Plant(params, *(col([getattr(p, f) for p in plants])[self.n_lin:]
                                     for f in ("c_factor", "d_factor", "g_factor")))  # per-row factors
        # C, D, g are computed once per evaluation when plant and model share their coefficients.
        self.shared_terms = params == nominal.params
        self.act = actuators
        self.lag = actuators.time_constant is not None and self.n_non > 0
        self.components = 6 if self.lag else 5
        self.use_applied = actuators.deso_input == "applied" and actuators.limited
        self.leader = leader

    def apply(self, mode: int | np.ndarray, Z: np.ndarray) -> np.ndarray:
        """``H_σ`` of each run applied to its rows of ``Z``, shape (R·N, m) or (J, R·N, m) (then
        ``mode`` may be an array (J,): each instant under its own mode)."""
        if not isinstance(mode, int | np.integer):
            out = np.empty_like(Z)
            for k in np.unique(mode):
                at = mode == k
                out[at] = self.apply(int(k), Z[at])
            return out
        H = self.H[mode]
        if self.dense:
            return np.matmul(H, Z.reshape(-1, self.n, Z.shape[-1])).reshape(Z.shape)
        if Z.ndim == 2:
            return H @ Z
        return (H @ Z.transpose(1, 0, 2).reshape(Z.shape[1], -1)).reshape(Z.shape[1], Z.shape[0], -1).transpose(1, 0, 2)

    def velocity(self, X: np.ndarray, kin: Kinematics | None = None) -> np.ndarray:
        """Earth-frame rates ``v_i``: the double integrator's own state, ``J(η)ν`` on the vehicle."""
        if not self.n_non:
            return X[..., 1]
        kin = kin or Kinematics(X[self.n_lin:, :, 0])
        v_non = kin.apply(X[self.n_lin:, :, 1])
        return np.concatenate([X[:self.n_lin, :, 1], v_non]) if self.n_lin else v_non

    def _network(self, t, X: np.ndarray, v: np.ndarray, seg: Segment):
        """``(e_p, e_v, ζ)``: what each row's law feeds back — its relative position (the relative
        estimate under (57), the sensed ``y`` under (101)) less the formation term ``(H r)_i``, the
        relative sum of the velocities it is sent — and the DESO's innovation (56); exact (ideal
        network) or from the held inputs."""
        k, held = seg.mode, seg.held
        b, p0, v0 = self.b[k], self.leader.p(t), self.leader.v(t)
        p, p_hat = X[..., 0], X[..., 2]
        p_sel = p_hat if self.all_deso else np.where(self.deso, p_hat, p)
        v_sel = X[..., 3] if self.all_deso else np.where(self.deso, X[..., 3], v)
        if held is None:  # ideal network: the exact relative states, now ((101)'s y is its r(p); ζ = H (p̂ − p))
            HZ = self.apply(k, np.concatenate([p_sel, v_sel, p_hat - p], axis=-1))
            return HZ[..., :5] - self.Hr[k] - b * p0, HZ[..., 5:10] - b * v0, HZ[..., 10:]
        need = [z for z, held_part in ((p_sel, held.rx_p), (v_sel, held.rx_v), (p, held.y)) if held_part is None]
        HZ = iter(np.split(self.apply(k, np.concatenate(need, axis=-1)), len(need), axis=-1)) if need else iter(())
        dt = self.dtilde[k]
        # Σ_j a_ij (q_i − q_j) + b_i (q_i − q_0) from the received q_j, q_0, or exact
        rx_p = held.rx_p if held.t_ref is None else predicted(held.rx_p, held.rx_v, t - held.t_ref)
        rel_p = dt * p_sel - rx_p if held.rx_p is not None else next(HZ) - b * p0
        rel_v = dt * v_sel - held.rx_v if held.rx_v is not None else next(HZ) - b * v0
        y = held.y if held.y is not None else next(HZ) - b * p0  # measured Σ a_ij (p_i − p_j) + b_i (p_i − p_0)
        e_p = (rel_p if self.all_deso else np.where(self.sensed, y, rel_p)) - self.Hr[k]
        return e_p, rel_v, innovation(rel_p, y)

    def _law(self, t, X: np.ndarray, v: np.ndarray, seg: Segment) -> tuple[np.ndarray, np.ndarray]:
        """``(u, ζ)``: the commanded input of each row's law (57)/(101) and the DESO's innovation (56)."""
        e_p, e_v, zeta = self._network(t, X, v, seg)
        d_hat = X[..., 4] if self.all_deso else self.compensates * X[..., 4]  # (57) cancels it, (101) does not
        return command((self.k1, self.k2), e_p, e_v, d_hat), zeta

    def _disturbance(self, t, seg: Segment) -> np.ndarray:
        """``d_i(t)``: the segment's constant and step parts plus the sines, (R·N, 5) (or (J, R·N, 5))."""
        d = seg.d_base
        for omega, phase, a in self.sines:
            d = d + np.sin(omega * t + phase) * a
        return d

    def _plant(self, t, X: np.ndarray, v: np.ndarray, u: np.ndarray, kin: Kinematics | None,
               seg: Segment, dX: np.ndarray) -> _Forces:
        """The plants' rates into ``dX`` (components 0, 1 and the lag's 5) under the input ``u``.

        The double integrator (49) takes ``u`` through the acceleration limit; the vehicle takes the
        feedback linearisation's τ (SPEC A3) through its actuators, plus ``τ_d = M J⁻¹ d``.
        """
        lin, non = slice(0, self.n_lin), slice(self.n_lin, self.rows)
        d = self._disturbance(t, seg)
        dX[..., 0] = v
        u_deso = u.copy() if self.use_applied else u
        tau = tau_applied = jdot_nu = None
        if self.n_lin:
            u_app = self.act.saturate_u(u[..., lin, :])
            dX[..., lin, :, 1] = u_app + d[..., lin, :]  # (49)
            if self.use_applied:
                u_deso[..., lin, :] = u_app
        if self.n_non:
            eta, nu = X[non, :, 0], X[non, :, 1]
            terms = ForceTerms.of(self.nominal.params, eta, nu)
            jdot_nu = kin.dot_apply(nu)  # J̇ν, shared by the linearisation, its inverse and η̈
            tau = feedback_linearization(self.nominal, eta, nu, u[non], kin, terms, jdot_nu)
            tau_applied = self.act.saturate_tau(tau)
            if self.lag:
                dX[non, :, 5] = (tau_applied - X[non, :, 5]) / self.act.time_constant
                tau_applied = X[non, :, 5]
            tau_d = self.plant.params.M_diag * kin.inverse_apply(d[non])  # τ_d = M J⁻¹ d (SPEC B4)
            dX[non, :, 1] = acceleration(self.plant, eta, nu, tau_applied + tau_d, terms if self.shared_terms else None)
            if self.use_applied:
                u_deso[non] = linearized_input(self.nominal, eta, nu, tau_applied, kin, terms, jdot_nu)
        if self.lag and self.n_lin:
            dX[..., lin, :, 5] = 0.0
        return _Forces(u_deso, tau, tau_applied, jdot_nu)

    def _observer(self, X: np.ndarray, u_deso: np.ndarray, zeta: np.ndarray, dX: np.ndarray) -> None:
        """The DESO (55)–(56) into ``dX`` (components 2–4): ``x̂̇ = A x̂ + B u − L ζ``."""
        dX[..., 2], dX[..., 3], dX[..., 4] = observer_rates(self.L_s, X[..., 3], X[..., 4], u_deso, zeta)
        if not self.all_deso:
            # The law (101) has no observer: its rows hold their (unused) estimates constant.
            dX[..., 2:5] *= self.deso[:, :, None]

    def rates(self, t, X: np.ndarray, seg: Segment, full: bool = False):
        """``dX/dt`` at time t (and the :class:`Extras` with ``full``): law, plant, observer.

        Linear-only loops also take a batch of instants: ``t`` of shape (J, 1, 1) and ``X`` of shape
        (J, R·N, 5, K), under one segment or under a :meth:`Segment.stack` of several (one per
        instant); every result then has the leading axis J (the same numbers as one at a time).
        """
        return self._evaluate(t, X, seg, full, observer=True)

    def extras(self, t, X: np.ndarray, seg: Segment) -> Extras:
        """The :class:`Extras` of :meth:`rates` alone (records and limit checks need no observer rates)."""
        return self._evaluate(t, X, seg, True, observer=False)[1]

    def _evaluate(self, t, X: np.ndarray, seg: Segment, full: bool, observer: bool):
        kin = Kinematics(X[self.n_lin:, :, 0]) if self.n_non else None
        v = self.velocity(X, kin)
        u, zeta = self._law(t, X, v, seg)
        dX = np.empty_like(X)
        forces = self._plant(t, X, v, u, kin, seg, dX)
        if observer:
            self._observer(X, forces.u_deso, zeta, dX)
        if not full:
            return dX
        eta_ddot = dX[..., 1]
        if self.n_non:
            eta_ddot = eta_ddot.copy()
            eta_ddot[self.n_lin:] = forces.jdot_nu + kin.apply(dX[self.n_lin:, :, 1])  # η̈ = J̇ν + Jν̇
        return dX, Extras(v, u, forces.u_deso, eta_ddot, forces.tau, forces.tau_applied)
