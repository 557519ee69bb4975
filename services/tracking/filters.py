"""The filter bank, batched over all tracks (numpy): an interacting multiple model of
motion models and, beside it, the static filter of the likelihood-ratio test. Pure.

State x = (x, y, vx, vy) in the world frame (length unit, length unit/s); measurement
z = (x, y), the centre of a detection. Per scan, with dt the time since the last scan,
each model m of the bank:

    x_m = F_m x_m            (predict)          F = [[I, dt I], [0, I]] (static: [[I, 0], [0, 0]])
    P_m = F_m P_m F_m^T + Q_m                   Q = sigma_a^2 G G^T, G = [dt^2/2 I, dt I]
    y = z - H x_m            (update)           H = [I 0]
    S = H P_m H^T + R
    K = P_m H^T S^-1
    x_m = x_m + K y
    P_m = (I - K H) P_m

``motion_model``: ``cv``, one constant-velocity model (``accel_std``, the first design);
``imm`` (default), an interacting multiple model bank (Blom & Bar-Shalom 1988) of a
constant-velocity model (``accel_std``) and a manoeuvre model (the same with
``maneuver_accel_std``), mixed each scan with the Markov transition probabilities
``p_switch``; the model probabilities follow the likelihood of each model's innovation,
mu_m ∝ c_m N(y_m; 0, S_m), and the published state is the mixture x = sum mu_m x_m,
P = sum mu_m (P_m + (x_m - x)(x_m - x)^T). The last model of every row is the static
filter of the lr test (velocity 0, position drifting by ``static_pos_std``), never mixed.
"""
from __future__ import annotations

import math

import numpy as np

from .params import TrackParams

H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
LOG_2PI = math.log(2.0 * math.pi)


def inv_2x2(S: np.ndarray) -> np.ndarray:
    """Inverse of a 2x2 matrix: [[d, -b], [-c, a]] / (a d - b c)."""
    a, b, c, d = S[0, 0], S[0, 1], S[1, 0], S[1, 1]
    det = a * d - b * c
    return np.array([[d, -b], [-c, a]]) / det


def make_F(dt: float) -> np.ndarray:
    """Constant-velocity transition for a step of dt s."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt  # x' = x + vx dt, y' = y + vy dt
    return F


def make_Q(dt: float, accel_std: float) -> np.ndarray:
    """Discrete white-noise acceleration: Q = sigma_a^2 G G^T, G = [dt^2/2, dt] per axis."""
    q = accel_std * accel_std
    a, b, c = 0.25 * dt ** 4, 0.5 * dt ** 3, dt * dt  # G G^T entries: dt^4/4, dt^3/2, dt^2
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = a * q
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = b * q
    Q[2, 2] = Q[3, 3] = c * q
    return Q


def model_matrices(dt: float, p: TrackParams) -> tuple[np.ndarray, np.ndarray]:
    """F (M + 1, 4, 4) and Q (M + 1, 4, 4) of the motion models for a step of dt s; the
    last one is the static filter of the lr test (not mixed into the others)."""
    Fs = np.diag([1.0, 1.0, 0.0, 0.0])
    Qs = np.zeros((4, 4))
    # static: p' = p + w, w ~ N(0, s^2 dt I) (the centre of a partly seen object drifts)
    Qs[0, 0] = Qs[1, 1] = p.static_pos_std ** 2 * dt
    Qs[2, 2] = Qs[3, 3] = 1e-12
    F = make_F(dt)
    if p.models == 1:
        return np.stack([F, Fs]), np.stack([make_Q(dt, p.accel_std), Qs])
    Qm = make_Q(dt, p.maneuver_accel_std)
    if p.motion_model == "imm-ct":
        return (np.stack([F, make_F_ct(dt, p.turn_rate), make_F_ct(dt, -p.turn_rate), Fs]),
                np.stack([make_Q(dt, p.accel_std), Qm, Qm, Qs]))
    return np.stack([F, F, Fs]), np.stack([make_Q(dt, p.accel_std), Qm, Qs])


def make_F_ct(dt: float, omega: float) -> np.ndarray:
    """Coordinated turn at a known rate ``omega`` (rad/s, counter-clockwise) for dt s:
    the velocity turns by omega dt, the position follows the arc."""
    wt = omega * dt
    s, c = math.sin(wt), math.cos(wt)
    if abs(omega) < 1e-9:
        return make_F(dt)
    a, b = s / omega, (1.0 - c) / omega
    # x' = x + a vx - b vy, y' = y + b vx + a vy, v' = Rot(omega dt) v
    return np.array([[1.0, 0.0, a, -b], [0.0, 1.0, b, a], [0.0, 0.0, c, -s], [0.0, 0.0, s, c]])


def transition_matrix(p: TrackParams) -> np.ndarray:
    """Markov model transitions Pi[i, j] = P(model j now | model i before), per scan."""
    if p.models == 1:
        return np.ones((1, 1))
    c_m, m_c = p.p_switch
    if p.models == 3:
        # CV -> either turn c_m / 2; a turn -> CV m_c, -> the other turn m_c / 4
        o = 0.25 * m_c
        return np.array([[1.0 - c_m, 0.5 * c_m, 0.5 * c_m],
                         [m_c, 1.0 - m_c - o, o], [m_c, o, 1.0 - m_c - o]])
    return np.array([[1.0 - c_m, c_m], [m_c, 1.0 - m_c]])


def inv2(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse and determinant of stacked 2x2 matrices (..., 2, 2)."""
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    det = a * d - b * c
    det = np.where(det > 1e-300, det, 1e-300)
    inv = np.empty_like(S)
    inv[..., 0, 0] = d / det
    inv[..., 0, 1] = -b / det
    inv[..., 1, 0] = -c / det
    inv[..., 1, 1] = a / det
    return inv, det



class FilterBank:
    """The motion models of every track (rows of the track table ``tab``: ``xm``, ``Pm``,
    ``mu``; the mixture in ``x``, ``P``), predicted and updated all at once."""

    def __init__(self, params: TrackParams):
        self.p = params
        self.M = params.models
        self.Pi = transition_matrix(params)
        mu0 = np.asarray(params.mu0, float)
        if self.M == 3:
            mu0 = np.array([mu0[0], 0.5 * mu0[1], 0.5 * mu0[1]])
        self.mu0 = mu0 / mu0.sum() if self.M > 1 else np.ones(1)
        self._dt_cache: tuple[float, np.ndarray, np.ndarray] | None = None

    def matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        c = self._dt_cache
        if c is None or c[0] != dt:
            F, Q = model_matrices(dt, self.p)
            c = self._dt_cache = (dt, F, Q)
        return c[1], c[2]

    def predict(self, tab: np.ndarray, dt: float) -> None:
        """Mix (imm) and predict every track's models by ``dt`` s; the mixture after."""
        if dt <= 0.0 or tab.size == 0:
            return
        F, Q = self.matrices(dt)
        M = self.M
        xm, Pm = tab["xm"], tab["Pm"]
        if M > 1:
            mu = tab["mu"]
            c = mu @ self.Pi                                     # c_j = sum_i Pi_ij mu_i
            w = mu[:, :, None] * self.Pi[None] / c[:, None, :]   # w_ij = Pi_ij mu_i / c_j
            wt = w.transpose(0, 2, 1)
            x, P = xm[:, :M], Pm[:, :M]
            x0 = wt @ x                                          # x0_j = sum_i w_ij x_i
            # P0_j = sum_i w_ij (P_i + (x_i - x0_j)(x_i - x0_j)^T)
            #      = sum_i w_ij (P_i + x_i x_i^T) - x0_j x0_j^T
            E = (P + x[..., :, None] * x[..., None, :]).reshape(-1, M, 16)
            P0 = (wt @ E).reshape(-1, M, 4, 4) - x0[..., :, None] * x0[..., None, :]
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
        mu = tab["mu"][rows][:, None, :]                      # (T, 1, M)
        x = (mu @ xm)[:, 0]
        E = (Pm + xm[..., :, None] * xm[..., None, :]).reshape(-1, M, 16)
        tab["x"][rows] = x
        tab["P"][rows] = (mu @ E).reshape(-1, 4, 4) - x[:, :, None] * x[:, None, :]

    def update(self, tab: np.ndarray, rows: np.ndarray, z: np.ndarray, R: np.ndarray,
                zs: np.ndarray | None = None) -> None:
        """Kalman update of every model of tracks ``rows`` (S,) with z (S, 2), R (S, 2, 2)
        (the static filter of the lr test with ``zs``); the model probabilities follow the
        innovation likelihoods; the lr test sums ln p(z | moving) - ln p(z | static)."""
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
            ll_mov = top + np.log((c * np.exp(lb - top[:, None])).sum(axis=1))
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
