"""The filter bank's stages compiled (numba): the IMM mixing and prediction, the Kalman
update with the model probabilities and the lr test, the two-point initialisation, the
re-anchoring and the mixture of every track, one pass over the tracks per call.

The arrays are the fields of the track table (``tab["xm"]``, ``tab["Pm"]``, ...: views,
written in place). The outputs are the bits of the numpy version (kept in
``tests/tracking/reference_filters.py``; ``tests/tracking/test_track_kernels.py``):
the same elementwise expressions, no fast-math, and numpy's order of every small matrix
product, which numpy hands to OpenBLAS:

* a matrix times a matrix (``gemm``): each entry a chain of fused multiply-adds over k
  in order from 0.0 (``fma(a_k, b_k, acc)``);
* a matrix times a column (``gemv``, 4 terms): the products in lanes, summed
  (p0 + p2) + (p1 + p3); 2 terms: ``fma(a0, b0, a1 b1)``; then 0.0 + that;
* the sums over the M models (the IMM's mixing ``mu Pi``, ``sum_i w_ij x_i``, ... and the
  mixture ``mu @ xm``): the products summed in order from 0.0, unfused (the reference
  writes them as loops over the models: numpy's matmul sums in lanes at M = 4);
* a sum over the M models (``mu.sum(axis=1)`` of an (S, M) array): in order from the
  first term (numpy reduces a short inner axis sequentially, not pairwise).

This is the order of the OpenBLAS kernels numpy uses on this machine (x86_64 with FMA);
the tests compare against numpy on the machine they run on.
"""
from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from shared.npsum import fmax, fmin

LOG_2PI = math.log(2.0 * math.pi)


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c rounded once (LLVM's ``llvm.fma.f64``), as OpenBLAS's kernels compute."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = args[0].type
        f = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(f, args)
    return sig, codegen


@njit(cache=True, error_model="numpy")
def mm4(A, B, out):
    """out = A @ B for 4x4 matrices, numpy's (OpenBLAS gemm) order."""
    for a in range(4):
        for b in range(4):
            acc = 0.0
            for k in range(4):
                acc = fma(A[a, k], B[k, b], acc)
            out[a, b] = acc


@njit(cache=True, error_model="numpy")
def mm4t(A, B, out):
    """out = A @ B^T for 4x4 matrices, numpy's (OpenBLAS gemm) order."""
    for a in range(4):
        for b in range(4):
            acc = 0.0
            for k in range(4):
                acc = fma(A[a, k], B[b, k], acc)
            out[a, b] = acc


@njit(cache=True, error_model="numpy")
def mix_rows(xm, Pm, mu, x, P, rows, M):
    """The published state of tracks ``rows``: x = sum_m mu_m x_m,
    P = sum_m mu_m (P_m + x_m x_m^T) - x x^T (numpy: ``mu @ xm``, ``mu @ E``)."""
    for t in rows:
        if M == 1:
            for a in range(4):
                x[t, a] = xm[t, 0, a]
                for b in range(4):
                    P[t, a, b] = Pm[t, 0, a, b]
            continue
        for a in range(4):
            acc = 0.0
            for m in range(M):
                acc = acc + mu[t, m] * xm[t, m, a]
            x[t, a] = acc
        for a in range(4):
            for b in range(4):
                acc = 0.0
                for m in range(M):
                    acc = acc + mu[t, m] * (Pm[t, m, a, b] + xm[t, m, a] * xm[t, m, b])
                P[t, a, b] = acc - x[t, a] * x[t, b]


@njit(cache=True, error_model="numpy")
def predict_all(xm, Pm, mu, x, P, F, Q, Pi, M):
    """Mix (imm: c = mu Pi, w_ij = Pi_ij mu_i / c_j, x0_j = sum_i w_ij x_i,
    P0_j = sum_i w_ij (P_i + x_i x_i^T) - x0_j x0_j^T) and predict every model of every
    track (x = F x, P = F P F^T + Q); the mixture after."""
    T = xm.shape[0]
    c = np.empty(M)
    w = np.empty((M, M))
    x0 = np.empty((M, 4))
    P0 = np.empty((M, 4, 4))
    FP = np.empty((4, 4))
    FPF = np.empty((4, 4))
    xn = np.empty(4)
    for t in range(T):
        if M > 1:
            # the sums over the models i in order from 0.0, unfused (the reference's loops)
            for j in range(M):
                acc = 0.0
                for i in range(M):
                    acc = acc + mu[t, i] * Pi[i, j]
                c[j] = acc
            for i in range(M):
                for j in range(M):
                    w[i, j] = mu[t, i] * Pi[i, j] / c[j]
            for j in range(M):
                for k in range(4):
                    acc = 0.0
                    for i in range(M):
                        acc = acc + w[i, j] * xm[t, i, k]
                    x0[j, k] = acc
                for a in range(4):
                    for b in range(4):
                        acc = 0.0
                        for i in range(M):
                            acc = acc + w[i, j] * (Pm[t, i, a, b] + xm[t, i, a] * xm[t, i, b])
                        P0[j, a, b] = acc - x0[j, a] * x0[j, b]
            for j in range(M):
                mu[t, j] = c[j]
                for a in range(4):
                    xm[t, j, a] = x0[j, a]
                    for b in range(4):
                        Pm[t, j, a, b] = P0[j, a, b]
        for m in range(M + 1):
            Fm = F[m]
            for a in range(4):     # F @ x: gemv, (p0 + p2) + (p1 + p3)
                xn[a] = 0.0 + ((Fm[a, 0] * xm[t, m, 0] + Fm[a, 2] * xm[t, m, 2])
                               + (Fm[a, 1] * xm[t, m, 1] + Fm[a, 3] * xm[t, m, 3]))
            mm4(Fm, Pm[t, m], FP)
            mm4t(FP, Fm, FPF)
            for a in range(4):
                xm[t, m, a] = xn[a]
                for b in range(4):
                    Pm[t, m, a, b] = FPF[a, b] + Q[m, a, b]
    mix_rows(xm, Pm, mu, x, P, np.arange(T), M)


@njit(cache=True, error_model="numpy")
def update_rows(xm, Pm, mu, x, P, llr, hits, rows, z, R, zs, M, Mlr, vmax, lr_skip, lr_max):
    """Kalman update of every model of tracks ``rows`` (S,) with z (S, 2), R (S, 2, 2)
    (the static filter, model M, with zs (S, 2)); mu_m ∝ c_m N(y_m; 0, S_m); the lr test
    adds ln p(z | moving) - ln p(z | static), capped at +-lr_max, p(z | moving) over the
    first Mlr models (the motion models: not the stop mode); the mixture after."""
    S = rows.size
    K = np.empty((4, 2))
    Pn = np.empty((4, 4))
    ll = np.empty(M + 1)
    e = np.empty(M)
    for s in range(S):
        t = rows[s]
        for m in range(M + 1):
            z0 = zs[s, 0] if m == M else z[s, 0]
            z1 = zs[s, 1] if m == M else z[s, 1]
            y0 = z0 - xm[t, m, 0]                       # y = z - H x
            y1 = z1 - xm[t, m, 1]
            S00 = Pm[t, m, 0, 0] + R[s, 0, 0]           # S = H P H^T + R
            S01 = Pm[t, m, 0, 1] + R[s, 0, 1]
            S10 = Pm[t, m, 1, 0] + R[s, 1, 0]
            S11 = Pm[t, m, 1, 1] + R[s, 1, 1]
            det = S00 * S11 - S01 * S10
            det = det if det > 1e-300 else 1e-300
            i00, i01, i10, i11 = S11 / det, -S01 / det, -S10 / det, S00 / det
            for a in range(4):                          # K = P H^T S^-1 (gemm)
                K[a, 0] = fma(Pm[t, m, a, 1], i10, fma(Pm[t, m, a, 0], i00, 0.0))
                K[a, 1] = fma(Pm[t, m, a, 1], i11, fma(Pm[t, m, a, 0], i01, 0.0))
            for a in range(4):                          # P = P - K (P H^T)^T (gemm)
                for b in range(4):
                    Pn[a, b] = Pm[t, m, a, b] - fma(K[a, 1], Pm[t, m, b, 1],
                                                     fma(K[a, 0], Pm[t, m, b, 0], 0.0))
            for a in range(4):
                for b in range(4):
                    Pm[t, m, a, b] = 0.5 * (Pn[a, b] + Pn[b, a])
            for a in range(4):                          # x = x + K y (gemv, 2 terms)
                xm[t, m, a] = xm[t, m, a] + (0.0 + fma(K[a, 0], y0, K[a, 1] * y1))
            # velocity cap: nothing moves faster than vmax
            v0, v1 = xm[t, m, 2], xm[t, m, 3]
            sp = math.hypot(v0, v1)
            if sp > vmax:
                f = vmax / fmax(sp, 1e-300)
                xm[t, m, 2], xm[t, m, 3] = v0 * f, v1 * f
            nis = i00 * y0 * y0 + 2.0 * i01 * y0 * y1 + i11 * y1 * y1
            ll[m] = -0.5 * nis - 0.5 * math.log(det) - LOG_2PI
        if M > 1:
            top = ll[0]
            for m in range(1, M):
                top = fmax(top, ll[m])
            for m in range(M):
                e[m] = mu[t, m] * math.exp(ll[m] - top)
            tot = e[0]
            for m in range(1, M):
                tot = tot + e[m]
            if Mlr == M:
                ll_mov = top + math.log(tot)
            else:       # ln sum_{m < Mlr} c_m N_m - ln sum_{m < Mlr} c_m
                tl = ll[0]
                for m in range(1, Mlr):
                    tl = fmax(tl, ll[m])
                el = mu[t, 0] * math.exp(ll[0] - tl)
                cl = mu[t, 0]
                for m in range(1, Mlr):
                    el = el + mu[t, m] * math.exp(ll[m] - tl)
                    cl = cl + mu[t, m]
                ll_mov = tl + math.log(el) - math.log(cl)
            for m in range(M):
                mu[t, m] = fmax(e[m] / tot, 1e-9)
        else:
            ll_mov = ll[0]
        inc = ll_mov - ll[M] if hits[t] >= lr_skip else 0.0
        llr[t] = fmin(fmax(llr[t] + inc, -lr_max), lr_max)
    mix_rows(xm, Pm, mu, x, P, rows, M)


@njit(cache=True, error_model="numpy")
def reanchor_rows(xm, Pm, mu, x, P, rows, z, R, M):
    """Position z with covariance R, not correlated with the velocity, in every model of
    tracks ``rows``; the mixture after."""
    for s in range(rows.size):
        t = rows[s]
        for m in range(M + 1):
            xm[t, m, 0], xm[t, m, 1] = z[s, 0], z[s, 1]
            for a in range(2):
                for b in range(2):
                    Pm[t, m, a, b] = R[s, a, b]
                    Pm[t, m, a, 2 + b] = 0.0
                    Pm[t, m, 2 + a, b] = 0.0
    mix_rows(xm, Pm, mu, x, P, rows, M)


@njit(cache=True, error_model="numpy")
def two_point_rows(xm, Pm, mu, x, P, x_seen, R_seen, rows, z, R, dt, M, vmax):
    """The motion models of tracks ``rows`` from the two-point difference: x = z,
    v = (z - z_1) / dt (capped at vmax), P = [[R, R / dt], [R / dt, (R + R_1) / dt^2]];
    the static filter keeps its own; the mixture after."""
    for s in range(rows.size):
        t = rows[s]
        d = fmax(dt[s], 1e-6)
        v0 = (z[s, 0] - x_seen[t, 0]) / d
        v1 = (z[s, 1] - x_seen[t, 1]) / d
        sp = math.hypot(v0, v1)
        if sp > vmax:
            f = vmax / fmax(sp, 1e-300)
            v0, v1 = v0 * f, v1 * f
        for m in range(M):
            xm[t, m, 0], xm[t, m, 1], xm[t, m, 2], xm[t, m, 3] = z[s, 0], z[s, 1], v0, v1
            for a in range(2):
                for b in range(2):
                    Pm[t, m, a, b] = R[s, a, b]
                    Pm[t, m, a, 2 + b] = R[s, a, b] / d
                    Pm[t, m, 2 + a, b] = R[s, a, b] / d
                    Pm[t, m, 2 + a, 2 + b] = (R[s, a, b] + R_seen[t, a, b]) / (d * d)
    mix_rows(xm, Pm, mu, x, P, rows, M)
