"""certificate.network — the steady-state errors the sensing noise alone causes: a periodic Lyapunov prediction."""

from __future__ import annotations

import numpy as np

from ...lmi.channel import Gains
from ..radius import dense_radius
from .model import DENSE_FLOW
from .period import DENSE_LIFTED, lifted

OBSERVE_POINTS = 4  # points per event interval at which the periodic covariance is averaged


def predicted_noise(topology, graphs, gains: Gains, settings=None) -> dict | None:
    """RMS tracking and disturbance-estimation errors the sensing noise alone causes, in steady state.

    The noise enters the lifted map linearly at each sensing sample, one independent draw per link
    (σ on x, y, z, σ_θ on θ, ψ — as verify draws it). With ``Φ`` the period map and ``Γ`` the map of
    the period's draws, the covariance at the period's start solves the discrete Lyapunov equation
    ``P = Φ P Φᵀ + Γ Γᵀ``; propagated through the period it is averaged over ``OBSERVE_POINTS``
    points of every event interval. Returned: the worst vehicle's ``sqrt(E ‖p_i − p_0 − r_i‖²)`` and
    ``sqrt(E ‖d̂_i − d_i‖²)`` over the five channels, and ``u_sd`` (5,): per DOF the largest standard
    deviation of the input ``u`` over the vehicles and the observed points of the period (m/s², rad/s²;
    None without noise, or when the loop diverges).
    Compare with verify's e_p and e_d, means over time of the *largest* vehicle's error norm: with no
    disturbance and no leader bias these are the same errors, and verify's are close to (typically
    within ±30 % of) the prediction; the tests compare the same statistic measured in simulation.
    """
    s = settings or topology.verify
    if s.sensing.ideal or not (s.sensing.noise or s.sensing.angle_noise):
        return None
    from scipy.linalg import solve_discrete_lyapunov

    op = lifted(topology, graphs, gains, s, "deso", noise=True)
    model, period = op.m, op.w.steps
    if model.nz > DENSE_FLOW or op.size > DENSE_LIFTED:
        return None
    inputs = op.samples * model.noise_links
    Phi = op(np.eye(op.size), np.zeros((inputs, op.size)))
    if dense_radius(Phi) >= 1:
        return None
    Gam = op(np.zeros((op.size, inputs)), np.eye(inputs))
    P = solve_discrete_lyapunov(Phi, Gam @ Gam.T)
    lam, V = np.linalg.eigh((P + P.T) / 2)
    root = V * np.sqrt(np.clip(lam, 0.0, None))  # P = root rootᵀ
    n = model.n
    acc = {"p": np.zeros(n), "d": np.zeros(n), "u": 0.0}

    def observe(z, mode, steps):
        U = model.matrix(mode)[model.block(1)]  # v̇ = u (49) with d = 0: the input is a row block of M_σ
        for f in range(OBSERVE_POINTS):
            at = round(f * steps / OBSERVE_POINTS)
            zt = z if at == 0 else model.flow(mode, at, s.dt) @ z
            w = steps / OBSERVE_POINTS  # grid steps this point stands for
            acc["p"] += w * np.sum(zt[model.block(0)] ** 2, axis=1)
            acc["d"] += w * np.sum(zt[model.block(4)] ** 2, axis=1)
            acc["u"] = max(acc["u"], float(np.sum((U @ zt) ** 2, axis=1).max()))  # worst point, not the mean

    op(np.concatenate([root, np.zeros((op.size, inputs))], axis=1),
       np.concatenate([np.zeros((inputs, op.size)), np.eye(inputs)], axis=1), observe)
    scale = 3 * s.sensing.noise ** 2 + 2 * s.sensing.angle_noise ** 2  # the five channels' noise variances
    sigma = np.array([s.sensing.noise] * 3 + [s.sensing.angle_noise] * 2)  # per DOF (m, rad)
    return {"e_p_rms": float(np.sqrt(scale * acc["p"].max() / period)),
            "e_d_rms": float(np.sqrt(scale * acc["d"].max() / period)),
            "u_sd": [float(x) for x in sigma * np.sqrt(acc["u"])]}
