"""sim — time integration of the closed loop between events.

Events (mode switches, disturbance steps, sensing and packet instants, records) lie on the grid of
``verify.dt``; between two of them the right-hand side is smooth, and the integrator steps across
with classical RK4, landing exactly on every event.

Step size. ``rk4`` steps by ``dt`` (the reference). ``auto`` (default) steps by the largest whole
multiple of ``dt`` that is at most the record interval and ``STABILITY / μ``, where ``μ`` is the
largest modulus of the closed loop's eigenvalues — the observer blocks ``A_s − λ L_s C_s`` and
the controller blocks ``A_0s + λ B_0s K_s`` at every mode's largest λ (the fastest poles), and
the actuators' lag ``1/T`` — which the certificate already knows. On ``[−2, 0]`` RK4's
amplification ``R(hμ)`` is at most 1/3 in modulus, so every fast transient is damped within a
few steps, while the slow modes that decide the metrics (``|hμ| ≪ 1``) are accurate to
``O((hμ)⁵)`` per step. The step of the slowest dynamics is not the point: the fast observer
poles are, and they are known in advance, so the step never has to be found by trial.

Error estimate. Each RK4 step is paired with the embedded third-order solution
``y + h (k1/6 + k2/3 + k3/3 + k5/6)``, ``k5 = f(t + h, y_new)`` — the next step's first stage, so
the estimate ``h/6 · |k5 − k4|`` costs no evaluation. It bounds the local error of the third-order
solution, hence (more than) that of RK4's, and is reported with the run.

Stiff loops. When even one grid step is too long for RK4 (``dt μ > STABILITY``, e.g. gains near
10⁴ on a weakly pinned fleet), ``auto`` chooses by what is simulated. The double integrator under
an ideal network without acceleration limits is linear and time-invariant between events, driven
by the leader's ramp, the disturbance's steps and sines: :class:`ExactLinear` propagates it
exactly (``method: exact``), mode by mode of H, with one small matrix exponential per eigenvalue
that carries the inputs as an exosystem (Van Loan's block): by eigh of H up to ``MODAL_LIMIT``
followers, above as a Chebyshev series of that small map in H itself (:mod:`uuvsynth.sim.chebyshev`:
one sparse product with H per degree, no eigenvectors), up to ``EXACT_LIMIT``. Anything else (the 5-DOF vehicle,
saturation) keeps RK4 with ``divisions`` sub-steps per grid step, ``|h μ| ≤ 2``,
within ``ROW_STEP_BUDGET``; beyond it, or ``rk4`` asked at an unstable ``dt``, is an
:class:`~uuvsynth.errors.IntegrationError` (exit 2), never a verdict on the plant.

Impaired networks. Between events the held network inputs are constant (or ramps, with
timestamped packets), so :class:`ExactLinear` also propagates the linear rows of an impaired
network exactly, whatever the stiffness; the choice is made in :mod:`uuvsynth.sim.simulation`
(docs/exact-propagation.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..certificate.events import predicted
from ..errors import IntegrationError
from ..graph.kernel import gershgorin
from ..lmi.channel import error_operator, expm
from ..lmi.laws import command
from . import chebyshev

STABILITY = 2.0  # |h μ| at most this: RK4 damps every closed-loop mode by 3× or more per step
RK4_LIMIT = 2.785  # |h μ| beyond which RK4 amplifies a real mode: the step, not the plant, diverges
ROW_STEP_BUDGET = 1e8  # RK4 steps × stacked rows a stiff explicit run may take (≈ 10 min on 100 followers)
EXACT_LIMIT = 100_000  # followers: up to this many a linear fleet is propagated exactly (≈ 5 KB per follower, run)
MODAL_LIMIT = 500  # followers: up to this many through eigh of H (dense, cached per mode); above, Chebyshev in H
MAX_PIECES = 2**12  # a step's Chebyshev series is sought over at most this many equal pieces of it
HORIZONS = 16  # instants of a span one stacked product reaches from its start (its maps: 16 step maps wide)


def rk4(f: Callable, t: float, X: np.ndarray, h: float, k1: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One classical Runge–Kutta step of ``X' = f(t, X)``; returns the new state and the last stage.

    ``k1`` may be passed when ``f(t, X)`` is known already (a record just evaluated it).
    """
    if k1 is None:
        k1 = f(t, X)
    k2 = f(t + h / 2, X + (h / 2) * k1)
    k3 = f(t + h / 2, X + (h / 2) * k2)
    k4 = f(t + h, X + h * k3)
    return X + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4), k4


def fastest_rate(L_s: np.ndarray, K_s: np.ndarray, baseline_K_s: np.ndarray, lambda_max,
                 time_constant: np.ndarray | None = None) -> float:
    """Largest modulus ``μ`` (1/s) of the closed-loop eigenvalues over the modes' largest λ."""
    lam = np.asarray([x for x in lambda_max if x > 0] or [0.0], dtype=float)
    l1, l2, l3 = L_s
    cubic = np.stack([np.ones_like(lam), lam * l1, lam * l2, lam * l3], axis=1)  # det(sI − A_s + λ L_s C_s)
    polys = [cubic] + [np.stack([np.ones_like(lam), -lam * k[1], -lam * k[0]], axis=1) for k in (K_s, baseline_K_s)]
    mu = max(float(np.max(np.abs(np.roots(c)))) if np.any(c[1:]) else 0.0 for P in polys for c in P)
    if time_constant is not None:
        mu = max(mu, float(1.0 / np.min(time_constant)))
    return mu


@dataclass(frozen=True)
class StepPlan:
    """What the integrator does: ``method`` over ``multiple`` grid steps ``dt`` at a time.

    ``method`` is ``"rk4"`` (RK4 at ``dt``), ``"auto"`` (RK4, step from the spectrum, split into
    ``divisions`` sub-steps per grid step when one is too long) or ``"exact"`` (:class:`ExactLinear`).
    """

    method: str
    dt: float
    multiple: int
    fastest_rate: float
    divisions: int = 1

    @property
    def h(self) -> float:
        return self.multiple * self.dt / self.divisions

    @property
    def stiffness(self) -> float:
        """``|h μ|`` of the fastest closed-loop mode."""
        return self.h * self.fastest_rate

    def finer(self, factor: int) -> StepPlan:
        """The same RK4 plan at a step ``factor`` times smaller (to confirm a divergence)."""
        return StepPlan(self.method, self.dt, 1, self.fastest_rate, self.divisions * self.multiple * factor)


def plan(method: str, dt: float, record_every: int, mu: float, *, n_steps: int = 0, rows: int = 0,
         exact: bool = False, where: str = "verify") -> StepPlan:
    """The step of ``method`` for grid ``dt``, records every ``record_every`` steps, fastest rate μ.

    ``exact``: the loop is one :class:`ExactLinear` can propagate (used only when RK4 at ``dt``
    is unstable). ``n_steps`` grid steps of ``rows`` stacked rows size the explicit budget;
    ``where`` (the topology file) starts the messages.

    Raises
    ------
    IntegrationError
        ``rk4`` at a ``dt`` beyond RK4's stability, or a stiff explicit run beyond ``ROW_STEP_BUDGET``.
    """
    if method == "rk4" or mu <= 0:
        if method == "rk4" and mu * dt > RK4_LIMIT:
            raise IntegrationError(
                f"{where}: verify.integrator: rk4 at dt = {dt:g} s is unstable for this loop "
                f"(|dt μ| = {mu * dt:.3g} > {RK4_LIMIT}, μ = {mu:.4g} 1/s); "
                f"use integrator auto or dt ≤ {STABILITY / mu:.2g} s")
        return StepPlan(method, dt, 1 if method == "rk4" else record_every, mu)
    if mu * dt <= STABILITY * (1 + 1e-9):
        return StepPlan(method, dt, int(max(1, min(record_every, np.floor(STABILITY / (mu * dt) + 1e-9)))), mu)
    if exact:
        return StepPlan("exact", dt, record_every, mu)
    divisions = int(np.ceil(mu * dt / STABILITY))
    if float(n_steps) * divisions * rows > ROW_STEP_BUDGET:
        raise IntegrationError(
            f"{where}: verify: the loop is stiff (μ = {mu:.4g} 1/s): RK4 needs a step of {dt / divisions:.2g} s, "
            f"{n_steps * divisions:,} steps of {rows:,} rows, beyond the budget of {ROW_STEP_BUDGET:.0e} row-steps; "
            "verify the linear model with an ideal network (propagated exactly), or shorten the run")
    return StepPlan(method, dt, 1, mu, divisions)


LARGE_FLEET = 100  # followers: from this many, an ideal linear fleet is propagated exactly (it pays)


def exact_preferred(s, n: int, accel_limited: bool) -> bool | None:
    """How ``auto`` treats the linear rows of ``n`` followers under the settings ``s`` (the one place
    this is decided): True, propagated exactly (an impaired network whose held inputs
    :meth:`ExactLinear.fits`; an ideal network of ``LARGE_FLEET`` to ``EXACT_LIMIT`` followers, where
    one eigendecomposition of H replaces many steps of many rows); False, RK4, and exact only where
    RK4 at ``dt`` would be unstable (small ideal fleets: the paper's published metrics come from RK4);
    None, never exact (a limit on the ideal network's inputs, a fleet beyond the limits).

    With an impaired network the loop is LTI between events with held inputs, and events are
    frequent: exact steps replace 4 right-hand sides each; an input limit is then handled by RK4 on
    the steps where it binds.
    """
    held_s, held_c = not s.sensing.ideal, not s.comms.ideal
    if held_s or held_c:
        return True if ExactLinear.fits(n, held_s, held_c) else None
    if accel_limited or n > EXACT_LIMIT:
        return None
    return n >= LARGE_FLEET


def splits(s, n: int, models) -> bool:
    """Whether linear and vehicle runs are simulated apart: the linear ones exactly, the vehicle's by
    RK4 (two stacks, one realisation each, merged in the order given)."""
    return (len(set(models)) > 1 and s.integrator == "auto" and not s.ideal_network
            and bool(exact_preferred(s, n, accel_limited=False)))


def choose(s, n: int, *, linear_only: bool, accel_limited: bool, mu: float, every: int, n_steps: int, rows: int,
           where: str) -> tuple[StepPlan, StepPlan | None]:
    """The integration plan of a run, and with exact propagation the RK4 plan of the steps where an
    input limit binds (:func:`exact_preferred`, :func:`plan`).

    Raises
    ------
    IntegrationError
        From :func:`plan`.
    """
    pref = exact_preferred(s, n, accel_limited) if linear_only else None
    if pref and s.integrator == "auto":
        exact = StepPlan("exact", s.dt, every, mu)
        if not accel_limited:
            return exact, None
        return exact, plan(s.integrator, s.dt, every, mu, n_steps=n_steps, rows=rows, where=where)
    return plan(s.integrator, s.dt, every, mu, n_steps=n_steps, rows=rows,
                exact=pref is not None and s.ideal_network, where=where), None


SENSED, RECEIVED = (0,), (1, 2, 3)  # columns of the laws' A1 (lmi.laws.coefficients): sensed y, received
MIXED_BLOCK_STATES = 400  # states per channel (5 N): a mixed coupling is propagated with one dense block up to this


class ExactLinear:
    """Exact propagation of stacked double-integrator runs between events (method ``exact``).

    Per output channel each run obeys ``ẋ_i = A0 x_i + Σ_c A1[:, c] s_ic + f_i(t)`` on its
    components ``[p, v, p̂, v̂, d̂]`` (:func:`uuvsynth.lmi.laws.coefficients`), where the signal
    of column ``c`` is, by what the network does with it:

    * ideal: ``s_ic = (H x_c)_i − b_i q_0(t)`` — coupled through H;
    * held sensing (column 0): ``s_i0 = y_i``, the held sensed sum — a known input;
    * held packets (columns 1–3): ``s_ic = d̃_i x_ic − rx_i(t)``, ``d̃ = diag(H)``, with the held
      received sum ``rx`` (predicted ``rx_p + (t − t_ref) rx_v`` with timestamps) — coupled through
      the diagonal ``D̃`` only.

    When every coupled column has the same matrix ``G`` (H, or ``D̃``), ``G = V Λ Vᵀ`` splits the
    fleet into the 5 × 5 blocks ``A0 + λ_k A1_G`` (``V = I`` for ``D̃``), built by
    :func:`~uuvsynth.lmi.channel.error_operator` at a column of eigenvalues; above ``MODAL_LIMIT``
    followers the step map of those blocks is applied as a Chebyshev series in H instead of through
    V (:mod:`uuvsynth.sim.chebyshev`; a step is split where the series over it does not fit). H on
    the sensed column with ``D̃`` on the received ones (held comms, ideal sensing) is one dense
    ``5N × 5N`` block per channel (the sum of two error operators), up to ``MIXED_BLOCK_STATES`` states.
    Over a step of length h from t0 the known inputs are ``Σ_j F_j ψ_j(s)`` with
    ``ψ = [1, s, sin ω s, cos ω s, …]`` generated by ``ẇ = S w``,
    ``w(0) = w0``; the exponential of ``[[A_k, w0ᵀ ⊗ I], [0, Sᵀ ⊗ I]] h`` (Van Loan) holds ``Φ_k``
    and the responses ``M_kj`` to each ψ_j, so ``x(t0 + h) = Φ_k x(t0) + Σ_j M_kj F_j`` holds
    exactly (to rounding). Samples, deliveries and losses change the held inputs at events only
    (:class:`uuvsynth.sim.impairments.Network`), so they are injected there.

    Parameters
    ----------
    loop : ClosedLoop
        Linear runs only; its ``Hr``, ``b``, ``dtilde``, ``sines`` and leader give the inputs.
    graphs : tuple of Graph
    parts : sequence of (A0, A1, e_u)
        One per run, each (5, 5), (5, 5), (5,).
    """

    E_D = np.array([0.0, 1.0, 0.0, 0.0, 0.0])  # the disturbance enters v only (49)

    def __init__(self, loop, graphs, parts):
        self.loop, self.graphs, self.R, self.n = loop, graphs, loop.R, loop.n
        self.omegas = [omega for omega, _, _ in loop.sines]
        nw = 2 + 2 * len(self.omegas)
        S = np.zeros((nw, nw))
        S[1, 0] = 1.0  # (s)' = 1
        for i, omega in enumerate(self.omegas):
            S[2 + 2 * i, 3 + 2 * i], S[3 + 2 * i, 2 + 2 * i] = omega, -omega  # (sin ωs)' = ω cos ωs, …
        w0 = np.zeros(nw)
        w0[0] = 1.0
        w0[3::2] = 1.0  # cos(0) = 1
        self.nw, self.S, self.w0 = nw, S, w0
        # the input's known part from the formation offsets per mode, (modes, R·N, 5): (57)/(101) at e_p = −H r
        self.formation = command((loop.k1, loop.k2), -loop.Hr, 0.0)
        # Runs of one law share their blocks: one group of rows per distinct (A0, A1).
        self.groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        for r, (A0, A1, e_u) in enumerate(parts):
            rows = np.arange(r * self.n, (r + 1) * self.n)
            for k, (B0, B1, _, idx) in enumerate(self.groups):
                if np.array_equal(A0, B0) and np.array_equal(A1, B1):
                    self.groups[k] = (B0, B1, e_u, np.r_[idx, rows])
                    break
            else:
                self.groups.append((A0, A1, e_u, rows))
        self._modal: dict = {}
        self._cache: dict = {}  # (mode, h, held kinds) → (pieces, maps) of one step
        self._stacks: dict = {}  # (mode, dt, steps, held kinds) → the stacked maps of a span, or None

    @staticmethod
    def fits(n: int, sensing_held: bool, comms_held: bool) -> bool:
        """Whether the loop of ``n`` followers can be propagated exactly (eigh of H or its Chebyshev
        series up to ``EXACT_LIMIT``, the diagonal, or the dense block of a mixed coupling)."""
        if comms_held and not sensing_held:
            return 5 * n <= MIXED_BLOCK_STATES
        return comms_held or n <= EXACT_LIMIT

    def _basis(self, mode: int, coupling: str):
        """How the coupling matrix is diagonalised: ``("modal", λ, V)`` by eigh of H up to
        ``MODAL_LIMIT`` followers, ``("chebyshev", g, H)`` above (H's spectrum lies in ``[0, g]``,
        Gershgorin's bound), or ``("modal", diag H, None)`` for ``D̃`` (``V = I``)."""
        key = (mode, coupling)
        if key not in self._modal:
            g = self.graphs[mode]
            if coupling == "H" and self.n > MODAL_LIMIT:
                self._modal[key] = ("chebyshev", gershgorin(g.H), g.H)
            elif coupling == "H":
                self._modal[key] = ("modal", *np.linalg.eigh(g.dense_H()))
            else:
                self._modal[key] = ("modal", g.degree + g.b, None)
        return self._modal[key]

    def _van_loan(self, A: np.ndarray, hs: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """The step maps ``W`` (K, q, M·m) of blocks A (K, m, m) over each horizon of ``hs`` (M,), side
        by side (last axis ``(horizon, component)``): rows ``[Φᵀ; Mᵀ]``, where ``M`` is the response to
        each ψ_j along each input direction (``dirs``, (D, 5)). One stacked exponential for all."""
        K, m, nw = A.shape[0], A.shape[1], self.nw
        D = m * (1 + nw)
        Z = np.zeros((K, D, D))
        Z[:, :m, :m] = A
        Z[:, :m, m:] = np.kron(self.w0[None], np.eye(m))
        Z[:, m:, m:] = np.kron(self.S.T, np.eye(m))
        hs = np.asarray(hs, dtype=float)
        E = expm(Z[None] * hs[:, None, None, None])  # (M, K, D, D)
        M = E[:, :, :m, m:].reshape(hs.size, K, m, nw, m // 5, 5)  # [h, k, a, j, vehicle, b] = M_kj[a, (vehicle, b)]
        # along direction d of each vehicle's components: Σ_b dirs[d, b] M[..., b]
        Md = np.einsum("hkajib,db->hkjida", M, dirs).reshape(hs.size, K, nw * (m // 5) * dirs.shape[0], m)
        W = np.concatenate([E[:, :, :m, :m].transpose(0, 1, 3, 2), Md], axis=2)  # (M, K, q, m)
        return W.transpose(1, 2, 0, 3).reshape(K, W.shape[2], hs.size * m)

    @staticmethod
    def _coupling(held) -> tuple[bool, bool, list, list]:
        """What ``held`` holds (sensing, comms) and the columns of A1 coupled through H and through D̃."""
        s_held, c_held = held is not None and held.y is not None, held is not None and held.rx_p is not None
        coupled = ([] if s_held else list(SENSED)) + ([] if c_held else list(RECEIVED))
        return s_held, c_held, coupled, list(RECEIVED) if c_held else []

    def _blocks(self, mode: int, h: float, held):
        """``(pieces, maps)``: per group of rows, the transform and the step map at ``mode`` with what
        ``held`` holds, over ``h / pieces`` — 1 piece unless a Chebyshev series over h does not fit."""
        s_held, c_held, coupled, diagonal = self._coupling(held)
        key = (mode, h, s_held, c_held)
        if key not in self._cache:
            pieces = 1
            while (maps := self._maps(mode, np.array([h / pieces]), coupled, diagonal, chebyshev.TOL / pieces)) is None:
                pieces *= 2
                if pieces > MAX_PIECES:
                    raise IntegrationError(f"exact propagation: no Chebyshev series of the step map over "
                                           f"{h:g} s within {chebyshev.TOL:g}, even in {MAX_PIECES} pieces")
            self._cache[key] = (pieces, _fused(maps))
        return self._cache[key]

    def _stacked(self, mode: int, dt: float, steps: tuple[int, ...], held) -> list | None:
        """The step maps of every group over each horizon ``steps · dt`` side by side (last axis
        ``(horizon, component)``), cached; None where stacking does not pay: the dense block of a mixed
        coupling (its maps grow with the horizons, N²) and Chebyshev series (their length is set by the
        longest horizon, so every horizon would cost as much as it)."""
        s_held, c_held, coupled, diagonal = self._coupling(held)
        key = (mode, dt, steps, s_held, c_held)
        if key not in self._stacks:
            stacked = None
            if not (coupled and (diagonal or self.n > MODAL_LIMIT)):
                maps = self._maps(mode, np.array(steps) * dt, coupled, diagonal, chebyshev.TOL)
                stacked = None if maps is None else _fused(maps)
            self._stacks[key] = stacked
        return self._stacks[key]

    def _maps(self, mode: int, hs: np.ndarray, coupled: list, diagonal: list, tol: float) -> list | None:
        """The step maps over each horizon of ``hs`` of every group of rows, side by side (None: no
        Chebyshev series within ``tol`` fits; the pieces of a step share its ``chebyshev.TOL``)."""
        out = []
        for A0, A1, e_u, rows in self.groups:
            dirs = np.stack([A1[:, 0], A1[:, 2], A1[:, 1] + A1[:, 3], e_u, self.E_D])  # directions of _inputs
            if coupled and diagonal:  # H and D̃ both: one dense block per channel, state (vehicle, component)
                g = self.graphs[mode]
                AH, AD = np.zeros_like(A1), np.zeros_like(A1)
                AH[:, coupled], AD[:, diagonal] = A1[:, coupled], A1[:, diagonal]
                A = error_operator(g.dense_H(), A0, AH) + error_operator(np.diag(g.degree + g.b), np.zeros_like(A0), AD)
                out.append(("dense", None, rows, self._van_loan(A[None], hs, dirs)))
                continue
            kind, lam, V = self._basis(mode, "H" if coupled else "D")
            A1c = np.zeros_like(A1)
            A1c[:, coupled or diagonal] = A1[:, coupled or diagonal]
            if kind == "chebyshev":  # lam is the spectrum's bound g, V is H
                W = chebyshev.fit(lambda x: self._van_loan(error_operator(x[:, None, None], A0, A1c), hs, dirs),
                                  lam, tol)  # called here, inside this iteration
                if W is None:
                    return None
                out.append((kind, (lam, V), rows, W))
            else:
                out.append((kind, V, rows, self._van_loan(error_operator(lam[:, None, None], A0, A1c), hs, dirs)))
        return out

    def _inputs(self, mode: int, t0: float, d_base: np.ndarray, held) -> np.ndarray:
        """Coefficients of ψ_j along each input direction, ``(R·N, 5, nw, 5)`` [row, channel, j, d].

        Directions ``d``: the sensed column ``A1[:, 0]``, the received position column ``A1[:, 2]``,
        the received velocity columns ``A1[:, 1] + A1[:, 3]``, the law's ``e_u`` and ``E_D``.
        """
        lp = self.loop
        b, vel, p0 = lp.b[mode], lp.leader.velocity, lp.leader.p(t0)
        C = np.zeros(d_base.shape + (self.nw, 5))
        C[:, :, 0, 3] = self.formation[mode]
        if held is not None and held.y is not None:
            C[:, :, 0, 0] = held.y
        else:  # Σ_j a_ij(p_i − p_j) + b_i(p_i − p_0(t)): the leader's part is known
            C[:, :, 0, 0] = -b * p0
            C[:, :, 1, 0] = -b * vel
        if held is not None and held.rx_p is not None:
            C[:, :, 0, 1] = -(held.rx_p if held.t_ref is None else predicted(held.rx_p, held.rx_v, t0 - held.t_ref))
            C[:, :, 0, 2] = -held.rx_v
            if held.t_ref is not None:
                C[:, :, 1, 1] = -held.rx_v
        else:
            C[:, :, 0, 1] = -b * p0
            C[:, :, 0, 2] = C[:, :, 1, 1] = -b * vel
        C[:, :, 0, 4] = d_base
        for i, (omega, phase, a) in enumerate(lp.sines):
            C[:, :, 2 + 2 * i, 4] = a * np.cos(omega * t0 + phase)  # sin(ω(t0+s)+φ) = … cos(ωt0+φ) sin ωs
            C[:, :, 3 + 2 * i, 4] = a * np.sin(omega * t0 + phase)  # + sin(ωt0+φ) cos ωs
        return C

    def advance(self, t0: float, h: float, X: np.ndarray, mode: int, d_base: np.ndarray, held=None) -> np.ndarray:
        """The state at ``t0 + h`` from ``X`` (``(R·N, 5, C)``, components beyond 5 kept), with the
        network inputs ``held`` (None: ideal) constant over the step."""
        pieces, maps = self._blocks(mode, h, held)
        for i in range(pieces):
            X = self._step(t0 + i * (h / pieces), maps, X, mode, d_base, held)[0]
        return X

    def advance_span(self, k0: int, dt: float, steps: np.ndarray, X: np.ndarray, mode: int,
                     d_base: np.ndarray, held=None) -> np.ndarray:
        """The states at grid index ``k0`` (``X`` itself) and at ``k0 + steps`` (increasing), shape
        ``(1 + len(steps),) + X.shape``, with ``held`` constant over the span.

        The same exact propagation as :meth:`advance` at each instant, but every chunk of up to
        ``HORIZONS`` instants is one product with the step maps from the chunk's start stacked side by
        side (the inputs' exosystem ψ is exact over any horizon): one right-hand side and one product
        instead of one of each per instant. Where stacking does not pay (:meth:`_stacked`) the chunk
        goes instant by instant. Times are ``(k0 + k) · dt``, as the step-by-step walk takes them.
        """
        out = np.empty((1 + len(steps),) + X.shape)
        out[0] = X
        base = 0
        for c in range(1, len(steps) + 1, HORIZONS):
            chunk = steps[c - 1:c - 1 + HORIZONS].tolist()
            maps = self._stacked(mode, dt, tuple(k - base for k in chunk), held)
            if maps is not None:
                self._step((k0 + base) * dt, maps, X, mode, d_base, held, out[c:c + len(chunk)])
            else:
                for i, k in enumerate(chunk):
                    out[c + i] = X = self.advance((k0 + base) * dt, (k - base) * dt, X, mode, d_base, held)
                    base = k
            X, base = out[c + len(chunk) - 1], chunk[-1]
        return out

    def _step(self, t0: float, maps: list, X: np.ndarray, mode: int, d_base: np.ndarray, held,
              out: np.ndarray | None = None) -> np.ndarray:
        """``maps`` (each over M horizons side by side) from ``t0``: the inputs' coefficients there, then
        each group's map; the states at the horizons into ``out`` (M,) + X.shape (default M = 1)."""
        C = self._inputs(mode, t0, d_base, held)
        if out is None:
            out = np.empty((1,) + X.shape)
        if X.shape[-1] > 5:  # components the maps do not touch (the actuator lag of vehicle rows)
            out[:, :, :, 5:] = X[None, :, :, 5:]
        n, M = self.n, out.shape[0]
        for kind, V, rows, W in maps:
            if kind == "fused":  # per-vehicle maps of equal groups (D̃ coupling): one batched product
                K = W.shape[0]
                c = C[rows].reshape(rows.size, 5, -1)
                z = np.concatenate([X[rows, :, :5], c], axis=2).reshape(K, -1, n, 5, W.shape[2])
                G = z.shape[1]
                y = z.transpose(0, 2, 1, 3, 4).reshape(K, n, G * 5, -1) @ W  # (K, n, G·5, 5M)
                out[:, rows, :, :5] = y.reshape(K, n, G, 5, M, 5).transpose(4, 0, 2, 1, 3, 5).reshape(M, -1, 5, 5)
                continue
            G = rows.size // n
            x = X[rows, :, :5].reshape(G, n, 5, 5)  # [run, vehicle, channel, component]
            c = C[rows].reshape(G, n, 5, -1)  # [run, vehicle, channel, (j, d)]
            if kind == "dense":  # one block over (vehicle, component), channels as a batch
                z = np.concatenate([x.transpose(0, 2, 1, 3).reshape(G, 5, -1),
                                    c.reshape(G, n, 5, self.nw, 5).transpose(0, 2, 3, 1, 4).reshape(G, 5, -1)], axis=2)
                y = (z @ W[0]).reshape(G, 5, M, n, 5).transpose(2, 0, 3, 1, 4)
                out[:, rows, :, :5] = y.reshape(M, -1, 5, 5)
                continue
            z = np.concatenate([x, c], axis=3).transpose(1, 0, 2, 3)  # [vehicle, run, channel, state and inputs]
            if kind == "chebyshev":  # W(H) z without V: one sparse product with H per coefficient
                y = chebyshev.apply(V[1], V[0], W, z.reshape(n, G * 5, -1))
            else:
                if V is not None:  # modal coordinates of H: one product over all runs
                    z = (V.T @ z.reshape(n, -1)).reshape(z.shape)
                y = z.reshape(n, G * 5, -1) @ W  # per mode k: (G·5, q) @ (q, 5 · horizons)
                if V is not None:
                    y = (V @ y.reshape(n, -1)).reshape(y.shape)
            out[:, rows, :, :5] = y.reshape(n, G, 5, M, 5).transpose(3, 1, 0, 2, 4).reshape(M, -1, 5, 5)
        return out


def _fused(maps: list) -> list:
    """Groups of equal size with per-vehicle maps (``("modal", None, …)``: the D̃ coupling) as one
    ``("fused", None, rows, W)`` entry with ``W`` of shape (groups, N, q, r); other maps as they are."""
    if len(maps) < 2 or any(kind != "modal" or V is not None for kind, V, _, _ in maps) \
            or len({rows.size for _, _, rows, _ in maps}) > 1:
        return maps
    return [("fused", None, np.concatenate([rows for _, _, rows, _ in maps]), np.stack([W for _, _, _, W in maps]))]
