"""The network event model simulated step by step, written from the documentation, not from uuvsynth.

The reference of tests/certificate/test_netcert.py and tests/study/test_netdesign.py, written from
``docs/verification.md`` ("The model of each impairment"): one output channel, relative to a leader
at rest at the origin; per grid step the exact exponential of the loop with the held inputs constant;
sampling instants ``round(k / (rate dt))``, lags ``round(lag / dt)`` steps, samples in a FIFO, the
first sample held until the first delivery; ``y_i = Σ_j a_ij (p_i − p_j) + b_i p_i`` and
``Σ_j a_ij q_j`` with the weights of the mode active when they are used.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy.linalg import expm


class Brute:
    """The event model simulated step by step, written from the docs (this module's docstring)."""

    def __init__(self, top, graphs, gains, settings, law: str):
        dt, n = settings.dt, top.n_followers
        self.n, self.dt = n, dt
        sched = top.schedule
        lengths = [round(t / dt) for t in sched.dwell]
        self.cycle = sum(lengths)
        self.mode_of = np.repeat(np.resize(np.array(sched.sequence), len(lengths)), lengths)
        s, c = settings.sensing, settings.comms
        self.sensed, self.comms = not s.ideal, not c.ideal
        period = self.cycle
        for rate in (s.rate if self.sensed else None, c.rate if self.comms else None):
            if rate is not None:  # the pattern repeats after k samples when k / (rate dt) is whole
                k = 1
                while abs(k / (rate * dt) - round(k / (rate * dt))) > 1e-9:
                    k += 1
                period = int(np.lcm(period, round(k / (rate * dt))))  # no rounding ties in these cases
        self.period = period
        self.rates = (s.rate, s.latency), (c.rate, c.delay)
        self.H = [g.dense_H() for g in graphs]
        self.adj = [np.diag(np.diag(h)) - h for h in self.H]  # a_ij off the diagonal
        self.deso = law == "deso"
        self.gains = gains
        self.rows = 5 if self.deso else 2
        self.extrapolate = self.comms and c.extrapolate  # held positions predicted: d/dt q_p = q_v
        self.flows = {}

    def instants(self, which: int, steps: int) -> tuple[set, int]:
        rate, lag_s = self.rates[which]
        lag = round(lag_s / self.dt)
        if rate is None:
            return set(range(steps + 1)), lag
        return {int(np.round(j / (rate * self.dt))) for j in range(int(steps * self.dt * rate) + 2)}, lag

    def rhs(self, m, x, ys, qp, qv):
        H, adj = self.H[m], self.adj[m]
        l1, l2, l3 = self.gains.L_s
        k1, k2 = self.gains.K_s if self.deso else self.gains.baseline_K_s
        p, v = x[0], x[1]
        d_tilde = np.diag(H)
        y = H @ (ys if self.sensed else p)
        if self.deso:
            ph, vh, dh = x[2], x[3], x[4]
            rel_p = d_tilde * ph - adj @ qp if self.comms else H @ ph
            rel_v = d_tilde * vh - adj @ qv if self.comms else H @ vh
            u = k1 * rel_p + k2 * rel_v - dh
            zeta = rel_p - y
            return np.array([v, u, vh - l1 * zeta, dh + u - l2 * zeta, -l3 * zeta])
        rel_v = d_tilde * v - adj @ qv if self.comms else H @ v
        return np.array([v, k1 * y + k2 * rel_v])

    def flow(self, m):
        """One step with the held inputs constant: exp of the right-hand side's matrix (by columns)."""
        if m not in self.flows:
            n, rows = self.n, self.rows
            size = rows * n + 3 * n
            J = np.zeros((size, size))
            for col in range(size):
                e = np.zeros(size)
                e[col] = 1.0
                J[:rows * n, col] = self.rhs(m, e[:rows * n].reshape(rows, n), e[rows * n:rows * n + n],
                                             e[-2 * n:-n], e[-n:]).ravel()
            if self.extrapolate:
                J[-2 * n:-n, -n:] = np.eye(n)
            self.flows[m] = expm(J * self.dt)
        return self.flows[m]

    def run(self, state: dict, k0: int, k1: int, every: int | None = None) -> list[float]:
        """Advance ``state`` (x, held_s, held_p, held_v, fifo_s, fifo_c) from index k0 to k1."""
        samp_s, lag_s = self.instants(0, k1) if self.sensed else (set(), 0)
        samp_c, lag_c = self.instants(1, k1) if self.comms else (set(), 0)
        n, norms = self.n, []
        st = state
        for k in range(k0, k1):
            if every and k % every == 0:
                norms.append(np.linalg.norm(st["x"]))
            x = st["x"]
            if k in samp_s:
                if st["held_s"] is None:
                    st["held_s"] = x[0].copy()  # the start-up hold
                st["fifo_s"].append((k + lag_s, x[0].copy()))
            while st["fifo_s"] and st["fifo_s"][0][0] == k:
                st["held_s"] = st["fifo_s"].popleft()[1]
            if k in samp_c:
                packet = (x[2].copy(), x[3].copy()) if self.deso else (x[0].copy(), x[1].copy())
                if st["held_p"] is None:
                    st["held_p"], st["held_v"] = packet
                st["fifo_c"].append((k + lag_c, packet))
            while st["fifo_c"] and st["fifo_c"][0][0] == k:
                q_p, q_v = st["fifo_c"].popleft()[1]
                # timestamped: the packet predicted over its age, lag_c steps
                st["held_p"], st["held_v"] = (q_p + lag_c * self.dt * q_v if self.extrapolate else q_p), q_v
            zero = np.zeros(n)
            full = np.concatenate([x.ravel(), st["held_s"] if self.sensed else zero,
                                   st["held_p"] if self.comms else zero, st["held_v"] if self.comms else zero])
            new = self.flow(int(self.mode_of[k % self.cycle])) @ full
            st["x"] = new[:self.rows * n].reshape(self.rows, n)
            if self.extrapolate:
                st["held_p"] = new[-2 * n:-n]
        if every and k1 % every == 0:
            norms.append(np.linalg.norm(st["x"]))
        return norms

    def growth(self, periods: int, tail: int) -> float:
        """Per-period growth ``(‖x_end‖ / ‖x_{end − tail}‖)^(1/tail)`` from a random start at t = 0."""
        x = np.random.default_rng(1).standard_normal((self.rows, self.n))
        state = {"x": x, "held_s": None, "held_p": None, "held_v": None, "fifo_s": deque(), "fifo_c": deque()}
        norms = self.run(state, 0, periods * self.period, every=self.period)
        return float((norms[-1] / norms[-1 - tail]) ** (1.0 / tail))

    def monodromy(self) -> np.ndarray:
        """The period map by brute force: one period simulated from each unit state, from an index past
        every lag; the samples in flight there are part of the state."""
        n, rows = self.n, self.rows
        k0 = self.period * 3
        flight = []
        for which, on in ((0, self.sensed), (1, self.comms)):
            samp, lag = self.instants(which, k0) if on else (set(), 0)
            flight.append(sorted(s for s in samp if s < k0 <= s + lag))
        width = [n, 2 * n]
        size = rows * n + (n if self.sensed else 0) + (2 * n if self.comms else 0) + sum(
            len(f) * w for f, w in zip(flight, width))

        def unpack(z):
            out, at = {}, rows * n
            out["x"] = z[:at].reshape(rows, n)
            out["held_s"], at = (z[at:at + n], at + n) if self.sensed else (None, at)
            out["held_p"], out["held_v"], at = (z[at:at + n], z[at + n:at + 2 * n], at + 2 * n) if self.comms else (
                None, None, at)
            lag_s, lag_c = round(self.rates[0][1] / self.dt), round(self.rates[1][1] / self.dt)
            out["fifo_s"] = deque()
            for s in flight[0]:
                out["fifo_s"].append((s + lag_s, z[at:at + n]))
                at += n
            out["fifo_c"] = deque()
            for s in flight[1]:
                out["fifo_c"].append((s + lag_c, (z[at:at + n], z[at + n:at + 2 * n])))
                at += 2 * n
            return out

        def pack(st):
            parts = [st["x"].ravel()] + ([st["held_s"]] if self.sensed else []) + (
                [st["held_p"], st["held_v"]] if self.comms else [])
            parts += [v for _, v in st["fifo_s"]] + [q for _, pv in st["fifo_c"] for q in pv]
            return np.concatenate(parts)

        cols = []
        for j in range(size):
            st = unpack(np.eye(size)[j].copy())
            self.run(st, k0, k0 + self.period)
            cols.append(pack(st))
        return np.array(cols).T
