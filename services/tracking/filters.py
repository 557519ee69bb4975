"""The filter bank, batched over all tracks (compiled stages: ``filter_kernel.py``): an interacting multiple model of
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
``imm``, an interacting multiple model bank (Blom & Bar-Shalom 1988) of a
constant-velocity model (``accel_std``) and a manoeuvre model (the same with
``maneuver_accel_std``), mixed each scan with the Markov transition probabilities
``p_switch``; the model probabilities follow the likelihood of each model's innovation,
mu_m ∝ c_m N(y_m; 0, S_m), and the published state is the mixture x = sum mu_m x_m,
P = sum mu_m (P_m + (x_m - x)(x_m - x)^T). ``imm-ct`` (default): a constant-velocity model
and two coordinated turns at +-``turn_rate``.

``stop_model`` (on by default, ``imm`` and ``imm-ct``): a stationary mode after the
motion models, F = [[I, 0], [0, 0]], Q = diag(sigma_a^2 dt^4/4 I, init_speed_std^2 I)
(``stop_Q``), entered from every motion with ``p_stop`` per scan and left for constant
velocity with ``p_start``: when a mover stops, the motion models' predictions run on
while the stop mode's stays, its likelihood takes the probability within a scan or two
and the mixture's velocity goes to 0 (the published covariance keeps the spread of the
modes). The lr test's motion
likelihood sums the motion models alone, so a static obstacle is still told from a mover.

The last model of every row is the static filter of the lr test (velocity 0, position
drifting by ``static_pos_std``), never mixed.
"""
from __future__ import annotations

import math

import numpy as np

from .arrays import LazyModule
from .params import TrackParams

_fk = LazyModule(f"{__package__}.filter_kernel")   # compiled stages (numba), on first use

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
    """F (M + 1, 4, 4) and Q (M + 1, 4, 4) of the modes for a step of dt s: the motion
    models, the stop mode (``stop_model``), then the static filter of the lr test (not
    mixed into the others)."""
    Fs = np.diag([1.0, 1.0, 0.0, 0.0])
    Qs = np.zeros((4, 4))
    # static: p' = p + w, w ~ N(0, s^2 dt I) (the centre of a partly seen object drifts)
    Qs[0, 0] = Qs[1, 1] = p.static_pos_std ** 2 * dt
    Qs[2, 2] = Qs[3, 3] = 1e-12
    F = make_F(dt)
    Fl, Ql = [F], [make_Q(dt, p.accel_std)]
    if p.moving_models > 1:
        Qm = make_Q(dt, p.maneuver_accel_std)
        if p.motion_model == "imm-ct":
            Fl += [make_F_ct(dt, p.turn_rate), make_F_ct(dt, -p.turn_rate)]
            Ql += [Qm, Qm]
        else:
            Fl.append(F)
            Ql.append(Qm)
    if p.stops:
        Fl.append(Fs)
        Ql.append(stop_Q(dt, p.accel_std, p.init_speed_std))
    return np.stack(Fl + [Fs]), np.stack(Ql + [Qs])


def stop_Q(dt: float, accel_std: float, start_speed_std: float) -> np.ndarray:
    """The stop mode's process noise: the position drifts as one scan of white acceleration
    (sigma_a^2 dt^4 / 4), the velocity is 0 with the variance of a start
    (``start_speed_std``^2: a new track's, ``init_speed_std``), uncorrelated. Its velocity
    never moves its own prediction (F zeroes it): it is what the motion models take when
    a stopped mover starts again (a patrol's reversal passes through a stop), and the
    spread the published covariance keeps while it stands."""
    q = 0.25 * dt ** 4 * accel_std * accel_std
    v = start_speed_std * start_speed_std
    return np.diag([q, q, v, v])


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
    """Markov model transitions Pi[i, j] = P(model j now | model i before), per scan: among
    the motion models by ``p_switch``; with the stop mode, every motion stops with
    ``p_stop`` and a stopped mover starts again (constant velocity) with ``p_start``."""
    n = p.moving_models
    c_m, m_c = p.p_switch
    if n == 3:
        # CV -> either turn c_m / 2; a turn -> CV m_c, -> the other turn m_c / 4
        o = 0.25 * m_c
        Pi = np.array([[1.0 - c_m, 0.5 * c_m, 0.5 * c_m],
                       [m_c, 1.0 - m_c - o, o], [m_c, o, 1.0 - m_c - o]])
    elif n == 2:
        Pi = np.array([[1.0 - c_m, c_m], [m_c, 1.0 - m_c]])
    else:
        Pi = np.ones((1, 1))
    if not p.stops:
        return Pi
    out = np.zeros((n + 1, n + 1))
    out[:n, :n] = Pi
    out[np.arange(n), np.arange(n)] -= p.p_stop
    out[:n, n] = p.p_stop
    out[n, 0], out[n, n] = p.p_start, 1.0 - p.p_start
    return out


def initial_mu(p: TrackParams) -> np.ndarray:
    """Mode probabilities of a new track: ``mu0`` over the motion models (imm-ct: the
    turns share the second), then ``p_stop`` for the stop mode."""
    n = p.moving_models
    if n == 1:
        mu = np.ones(1)
    else:
        mu0 = np.asarray(p.mu0, float)
        mu = np.array([mu0[0], 0.5 * mu0[1], 0.5 * mu0[1]]) if n == 3 else mu0[:2]
        mu = mu / mu.sum()
    if p.stops:
        mu = np.append((1.0 - p.p_stop) * mu, p.p_stop)
    return mu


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
        self.Mlr = params.moving_models   # the modes of the lr test's motion likelihood
        self.Pi = transition_matrix(params)
        self.mu0 = initial_mu(params)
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
        _fk.predict_all(tab["xm"], tab["Pm"], tab["mu"], tab["x"], tab["P"], F, Q, self.Pi,
                        self.M)

    def mix(self, tab: np.ndarray, rows: np.ndarray | None = None) -> None:
        """The published state: x = sum_m mu_m x_m,
        P = sum_m mu_m (P_m + (x_m - x)(x_m - x)^T) = sum_m mu_m (P_m + x_m x_m^T) - x x^T."""
        rows = np.arange(tab.size) if rows is None else np.ascontiguousarray(rows, np.intp)
        _fk.mix_rows(tab["xm"], tab["Pm"], tab["mu"], tab["x"], tab["P"], rows, self.M)

    def update(self, tab: np.ndarray, rows: np.ndarray, z: np.ndarray, R: np.ndarray,
               zs: np.ndarray | None = None) -> None:
        """Kalman update of every model of tracks ``rows`` (S,) with z (S, 2), R (S, 2, 2)
        (the static filter of the lr test with ``zs``, z if None); the model probabilities
        follow the innovation likelihoods; the lr test sums
        ln p(z | moving) - ln p(z | static), p(z | moving) over the motion models alone
        (the stop mode is static too)."""
        p = self.p
        _fk.update_rows(tab["xm"], tab["Pm"], tab["mu"], tab["x"], tab["P"], tab["llr"],
                        tab["hits"], np.ascontiguousarray(rows, np.intp), _f2(z), _f22(R),
                        _f2(z if zs is None else zs), self.M, self.Mlr,
                        float(p.max_obstacle_speed),
                        int(p.lr_skip), float(p.lr_max))

    def reanchor(self, tab: np.ndarray, rows: np.ndarray, z: np.ndarray, R: np.ndarray) -> None:
        """A new shape moves the reference point "centre": put the position there with
        covariance R, not correlated with the velocity (it is not a motion). The velocity
        is kept (the first design reset a static track's to 0: measured worse)."""
        _fk.reanchor_rows(tab["xm"], tab["Pm"], tab["mu"], tab["x"], tab["P"],
                          np.ascontiguousarray(rows, np.intp), _f2(z), _f22(R), self.M)

    def two_point(self, tab: np.ndarray, rows: np.ndarray, z: np.ndarray, R: np.ndarray,
                  dt: np.ndarray) -> None:
        """Initialise the motion models of tracks ``rows`` (S,) at their second detection z
        (S, 2), R (S, 2, 2), dt (S,) s after the first (``x_seen``, ``R_seen``): the
        two-point difference x = z, v = (z - z_1) / dt, P = [[R, R / dt],
        [R / dt, (R + R_1) / dt^2]] (the static filter keeps its own update)."""
        _fk.two_point_rows(tab["xm"], tab["Pm"], tab["mu"], tab["x"], tab["P"],
                           tab["x_seen"], tab["R_seen"], np.ascontiguousarray(rows, np.intp),
                           _f2(z), _f22(R), np.asarray(dt, float).reshape(-1),
                           self.M, float(self.p.max_obstacle_speed))


def _f2(a) -> np.ndarray:
    """(S, 2) float array (one type for the kernels)."""
    return np.asarray(a, float).reshape(-1, 2)


def _f22(a) -> np.ndarray:
    """(S, 2, 2) float array."""
    return np.asarray(a, float).reshape(-1, 2, 2)


def warm() -> None:
    """Compile (or load from the cache) the filter stages with the tracker's argument
    types where ``goanav warm``'s episodes may not reach them (the mixture of a few
    rows alone: the members of a merged cluster)."""
    from .tracks import track_dtype
    tab = np.zeros(2, track_dtype(3))
    _fk.mix_rows(tab["xm"], tab["Pm"], tab["mu"], tab["x"], tab["P"], np.zeros(1, np.intp), 3)
