"""The numpy version of the filter bank's stages (``services/tracking/filters.py``
before they were compiled, ``filter_kernel.py``): the kernels must give its bits
(``test_track_kernels.py``)."""
from __future__ import annotations

import numpy as np

from services.tracking.filters import LOG_2PI, FilterBank, inv2


class NumpyFilterBank(FilterBank):
    """``FilterBank`` with its stages in numpy (batched over the tracks)."""

    def predict(self, tab: np.ndarray, dt: float) -> None:
        """Mix (imm) and predict every track's models by ``dt`` s; the mixture after."""
        if dt <= 0.0 or tab.size == 0:
            return
        F, Q = self.matrices(dt)
        M = self.M
        xm, Pm = tab["xm"], tab["Pm"]
        if M > 1:
            # every sum over the models i in order from 0.0, unfused
            mu, Pi = tab["mu"], self.Pi
            c = 0.0
            for i in range(M):
                c = c + mu[:, i, None] * Pi[i]                   # c_j = sum_i Pi_ij mu_i
            w = mu[:, :, None] * Pi[None] / c[:, None, :]       # w_ij = Pi_ij mu_i / c_j
            x, P = xm[:, :M], Pm[:, :M]
            # P0_j = sum_i w_ij (P_i + (x_i - x0_j)(x_i - x0_j)^T)
            #      = sum_i w_ij (P_i + x_i x_i^T) - x0_j x0_j^T
            E = P + x[..., :, None] * x[..., None, :]
            x0, EP = 0.0, 0.0
            for i in range(M):
                x0 = x0 + w[:, i, :, None] * x[:, i, None]      # x0_j = sum_i w_ij x_i
                EP = EP + w[:, i, :, None, None] * E[:, i, None]
            P0 = EP - x0[..., :, None] * x0[..., None, :]
            xm = np.concatenate([x0, xm[:, M:]], axis=1)
            Pm = np.concatenate([P0, Pm[:, M:]], axis=1)
            tab["mu"] = c
        tab["xm"] = (F @ xm[..., None])[..., 0]                 # x = F x
        tab["Pm"] = F @ Pm @ F.transpose(0, 2, 1) + Q            # P = F P F^T + Q
        self.mix(tab)

    def mix(self, tab: np.ndarray, rows: np.ndarray | None = None) -> None:
        """The published state: x = sum_m mu_m x_m,
        P = sum_m mu_m (P_m + (x_m - x)(x_m - x)^T) = sum_m mu_m (P_m + x_m x_m^T) - x x^T."""
        if rows is None:
            rows = slice(None)
        M = self.M
        xm, Pm = tab["xm"][rows, :M], tab["Pm"][rows, :M]
        if M == 1:
            tab["x"][rows] = xm[:, 0]
            tab["P"][rows] = Pm[:, 0]
            return
        mu = tab["mu"][rows]                                  # (T, M)
        E = Pm + xm[..., :, None] * xm[..., None, :]
        # mu @ xm, mu @ E: the products summed over the models in order from 0.0, unfused
        # (numpy's matmul of (T, 1, M) stacks for M <= 3; at M = 4 OpenBLAS sums in lanes)
        x, EP = 0.0, 0.0
        for m in range(M):
            x = x + mu[:, m, None] * xm[:, m]
            EP = EP + mu[:, m, None, None] * E[:, m]
        tab["x"][rows] = x
        tab["P"][rows] = EP - x[:, :, None] * x[:, None, :]

    def update(self, tab: np.ndarray, rows: np.ndarray, z: np.ndarray, R: np.ndarray,
                zs: np.ndarray | None = None) -> None:
        """Kalman update of every model of tracks ``rows`` (S,) with z (S, 2), R (S, 2, 2)
        (the static filter of the lr test with ``zs``); the model probabilities follow the
        innovation likelihoods; the lr test sums ln p(z | moving) - ln p(z | static),
        p(z | moving) over the motion models alone."""
        M = self.M
        xm, Pm = tab["xm"][rows], tab["Pm"][rows]            # (S, M + 1, 4), (S, M + 1, 4, 4)
        zz = np.repeat(z[:, None, :], M + 1, axis=1)
        if zs is not None:
            zz[:, M] = zs
        y = zz - xm[..., :2]                                  # y = z - H x
        S = Pm[..., :2, :2] + R[:, None]                      # S = H P H^T + R
        Si, det = inv2(S)
        PHt = Pm[..., :, :2]                                  # P H^T  (S, M + 1, 4, 2)
        K = PHt @ Si                                          # K = P H^T S^-1
        xm = xm + (K @ y[..., None])[..., 0]                  # x = x + K y
        Pm = Pm - K @ PHt.transpose(0, 1, 3, 2)               # P = (I - K H) P
        Pm = 0.5 * (Pm + Pm.transpose(0, 1, 3, 2))
        # velocity cap: nothing moves faster than max_obstacle_speed
        v = xm[..., 2:]
        sp = np.hypot(v[..., 0], v[..., 1])
        over = sp > self.p.max_obstacle_speed
        if over.any():
            xm[..., 2:] = np.where(over[..., None], v * (self.p.max_obstacle_speed
                                                          / np.maximum(sp, 1e-300))[..., None], v)
        tab["xm"][rows] = xm
        tab["Pm"][rows] = Pm
        y0, y1 = y[..., 0], y[..., 1]
        nis = Si[..., 0, 0] * y0 * y0 + 2.0 * Si[..., 0, 1] * y0 * y1 + Si[..., 1, 1] * y1 * y1
        ll = -0.5 * nis - 0.5 * np.log(det) - LOG_2PI        # ln N(y; 0, S)  (S, M + 1)
        if M > 1:
            c = tab["mu"][rows]                               # predicted model probabilities
            lb = ll[:, :M]
            mu = c * np.exp(lb - lb.max(axis=1, keepdims=True))
            mu /= mu.sum(axis=1, keepdims=True)               # mu_m ∝ c_m N(y; 0, S_m)
            tab["mu"][rows] = np.maximum(mu, 1e-9)
            # ln p(z | moving) = ln sum_m c_m N(y_m; 0, S_m)
            top = lb.max(axis=1)
            if self.Mlr == M:
                ll_mov = top + np.log((c * np.exp(lb - top[:, None])).sum(axis=1))
            else:   # over the motion models alone (not the stop mode)
                ln, cl = ll[:, :self.Mlr], c[:, :self.Mlr]
                tl = ln.max(axis=1)
                ll_mov = (tl + np.log((cl * np.exp(ln - tl[:, None])).sum(axis=1))
                          - np.log(cl.sum(axis=1)))
        else:
            ll_mov = ll[:, 0]
        lim = self.p.lr_max
        # the second detection of a track only initialises its velocity: no evidence yet
        inc = np.where(tab["hits"][rows] >= self.p.lr_skip, ll_mov - ll[:, M], 0.0)
        tab["llr"][rows] = np.clip(tab["llr"][rows] + inc, -lim, lim)
        self.mix(tab, rows)

    def reanchor(self, tab: np.ndarray, rows: np.ndarray, z: np.ndarray, R: np.ndarray) -> None:
        """A new shape moves the reference point "centre": put the position there with
        covariance R, not correlated with the velocity (it is not a motion). The velocity
        is kept (the first design reset a static track's to 0: measured worse)."""
        xm, Pm = tab["xm"][rows], tab["Pm"][rows]
        xm[..., :2] = z[:, None, :]
        Pm[..., :2, :2] = R[:, None]
        Pm[..., :2, 2:] = 0.0
        Pm[..., 2:, :2] = 0.0
        tab["xm"][rows] = xm
        tab["Pm"][rows] = Pm
        self.mix(tab, rows)


    def two_point(self, tab: np.ndarray, rows: np.ndarray, z: np.ndarray, R: np.ndarray,
                  dt: np.ndarray) -> None:
        """Initialise the motion models of tracks ``rows`` (S,) at their second detection z
        (S, 2), R (S, 2, 2), dt (S,) s after the first (``x_seen``, ``R_seen``): the
        two-point difference x = z, v = (z - z_1) / dt, P = [[R, R / dt],
        [R / dt, (R + R_1) / dt^2]] (the static filter keeps its own update)."""
        M = self.M
        dt = np.maximum(dt, 1e-6)[:, None]
        v = (z - tab["x_seen"][rows]) / dt
        sp = np.hypot(v[:, 0], v[:, 1])
        vmax = self.p.max_obstacle_speed
        v = np.where((sp > vmax)[:, None], v * (vmax / np.maximum(sp, 1e-300))[:, None], v)
        d = dt[:, :, None]
        P = np.zeros((rows.size, 4, 4))
        P[:, :2, :2] = R
        P[:, :2, 2:] = P[:, 2:, :2] = R / d
        P[:, 2:, 2:] = (R + tab["R_seen"][rows]) / (d * d)
        xm, Pm = tab["xm"][rows], tab["Pm"][rows]
        xm[:, :M, :2] = z[:, None]
        xm[:, :M, 2:] = v[:, None]
        Pm[:, :M] = P[:, None]
        tab["xm"][rows] = xm
        tab["Pm"][rows] = Pm
        self.mix(tab, rows)
