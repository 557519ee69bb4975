"""The own-extent tests in numpy (``services/tracking/ownership.py`` before it was compiled:
``ownership_kernel.py``), kept to check the kernels bit for bit
(``test_ownership_kernel.py``).

What they compute: the module docstring of ``services/tracking/ownership.py``.
"""
from __future__ import annotations

import numpy as np

from services.tracking.arrays import flatnonzero
from services.tracking.extent import cluster_rows
from services.tracking.segmentation import Detections


def point_labels(dets: Detections) -> np.ndarray:
    """(N,) the detection of each of ``dets.xy`` (-1: none)."""
    lab = np.full(dets.xy.shape[0], -1, np.intp)
    st, cnt = dets.clusters.starts, dets.clusters.counts
    if st.size:
        first = np.repeat(np.cumsum(cnt) - cnt, cnt)
        idx = np.repeat(st, cnt) + (np.arange(int(cnt.sum())) - first)
        lab[idx] = np.repeat(np.arange(st.size), cnt)
    return lab


def box_coords(pts: np.ndarray, centre: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(N, T, 2) points ``pts`` (N, 2) in the axes of T boxes (centre (T, 2), theta (T,)):
    R(theta)^T (p - c)."""
    rel = pts[:, None, :] - centre[None, :, :]
    c, s = np.cos(theta)[None, :], np.sin(theta)[None, :]
    out = np.empty(rel.shape)
    out[..., 0] = rel[..., 0] * c + rel[..., 1] * s
    out[..., 1] = rel[..., 1] * c - rel[..., 0] * s
    return out


def inside(q: np.ndarray, is_c: np.ndarray, radius: np.ndarray, size: np.ndarray,
           margin: np.ndarray) -> np.ndarray:
    """(N, T) whether points, given in each outline's axes ``q`` (N, T, 2), lie inside it
    deeper than ``margin`` (T,) or (N, T): a circle of ``radius`` (T,), else a box of
    ``size`` (T, 2)."""
    in_c = np.hypot(q[..., 0], q[..., 1]) < radius - margin
    in_b = ((np.abs(q[..., 0]) < 0.5 * size[:, 0] - margin)
            & (np.abs(q[..., 1]) < 0.5 * size[:, 1] - margin))
    return np.where(is_c, in_c, in_b)


def held(q: np.ndarray, is_c: np.ndarray, radius: np.ndarray, size: np.ndarray,
         margin: np.ndarray, oq: np.ndarray) -> np.ndarray:
    """(N, T) whether points ``q`` (N, T, 2, in each outline's axes) belong to the
    outline as a solid seen from the sensor at ``oq`` (T, 2, in the same axes): inside it
    deeper than ``margin`` (T,) or (N, T), or on a part of it that faces the sensor
    (within the margin of the boundary; a box face with the sensor outside its plane,
    more than the margin from the face's ends; a circle's arc within 60 degrees of
    facing it). A neighbour touching a side that the sensor cannot see is not held."""
    deep = inside(q, is_c, radius, size, margin)
    m = np.broadcast_to(margin, q.shape[:2])
    # circles: the band |q| = r +- m, facing the sensor
    n = np.hypot(q[..., 0], q[..., 1])
    to = oq[None] - q
    nt = np.hypot(to[..., 0], to[..., 1])
    facing = (q * to).sum(axis=-1) > 0.5 * n * nt
    band_c = (np.abs(n - radius) <= m) & facing
    # boxes: per axis a, the face sign(q_a) h_a within the margin, the sensor outside its
    # plane, and the point more than the margin from the face's ends along the other axis
    h = 0.5 * size[None]
    ab = np.abs(q)
    sg = np.where(q >= 0.0, 1.0, -1.0)
    face = (np.abs(ab - h) <= m[..., None]) & (sg * oq[None] > h) \
        & (ab[..., ::-1] < h[..., ::-1] - m[..., None])
    band_b = face.any(axis=-1)
    return deep | np.where(is_c, band_c, band_b)


def free_in_view(view, xy: np.ndarray, margin: np.ndarray) -> np.ndarray:
    """(...) whether points ``xy`` (..., 2) lie in the free space of ``view``
    (``segmentation.ScanView``): inside its field of view and range, and the beam nearest
    their bearing and both its neighbours went farther than the point by ``margin``
    (broadcast with xy[..., 0]; no return: farther)."""
    shape = xy.shape[:-1]
    flat = xy.reshape(-1, 2)
    d = flat - view.origin
    dist = np.hypot(d[:, 0], d[:, 1])
    b = np.arctan2(d[:, 1], d[:, 0])
    n = view.ranges.size
    inc = view.inc
    fi = np.mod(b - view.angle0, 2.0 * np.pi) / inc if inc > 0 else \
        -np.mod(view.angle0 - b, 2.0 * np.pi) / inc
    i = np.rint(fi).astype(np.int64)
    if view.full_circle:
        ok = np.ones(i.size, bool)
        idx = np.mod(i[:, None] + np.array([-1, 0, 1]), n)
    else:
        ok = (i >= 1) & (i < n - 1)
        idx = np.clip(i[:, None] + np.array([-1, 0, 1]), 0, n - 1)
    far = view.ranges[idx].min(axis=1)
    m = np.broadcast_to(margin, shape).reshape(-1)
    return (ok & (dist + m < view.range_max) & (far > dist + m)).reshape(shape)


# sample points of a remembered outline for the free-space test: a 5 x 5 grid over a box
# (in units of its half sides), a ring of 8 and the centre over a circle
_GRID = np.stack(np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5)), -1).reshape(-1, 2)
_A8 = np.arange(8) * np.pi / 4
_RING = np.concatenate([np.stack([np.cos(_A8), np.sin(_A8)], 1), np.zeros((1, 2))])


def near_pairs(dets: Detections, centre: np.ndarray, reach: np.ndarray,
               of: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The (return, disc) pairs with the return within ``reach`` (K,) of ``centre`` (K, 2):
    return indices into ``dets.xy`` and disc indices (P,), in no particular order (the
    returns of detections only; ``of``: of these detections only). A detection is tested
    first by the disc around its centre through its farthest return."""
    st, cnt = dets.clusters.starts, dets.clusters.counts
    e = np.zeros(0, np.intp)
    dj = flatnonzero(cnt > 0) if of is None else of[cnt[of] > 0]
    if not dj.size or not centre.shape[0]:
        return e, e
    first = np.repeat(np.cumsum(cnt[dj]) - cnt[dj], cnt[dj])
    idx = np.repeat(st[dj], cnt[dj]) + (np.arange(int(cnt[dj].sum())) - first)
    own_c = np.repeat(dets.centre[dj], cnt[dj], axis=0)
    r_pts = np.hypot(*(dets.xy[idx] - own_c).T)
    r_det = np.maximum.reduceat(r_pts, np.cumsum(cnt[dj]) - cnt[dj])
    dd = np.hypot(*(dets.centre[dj][None, :, :] - centre[:, None, :]).transpose(2, 0, 1))
    kk, jj = np.nonzero(dd <= (reach[:, None] + r_det[None, :]) * (1.0 + 1e-9))
    n = cnt[dj][jj]
    pk = np.repeat(kk, n)
    f = np.repeat(np.cumsum(n) - n, n)
    pn = np.repeat(st[dj][jj], n) + (np.arange(int(n.sum())) - f)
    d = dets.xy[pn] - centre[pk]
    ok = d[:, 0] ** 2 + d[:, 1] ** 2 <= reach[pk] ** 2
    return pn[ok], pk[ok]


def own_span(dets: Detections, js: np.ndarray, xp: np.ndarray, theta: np.ndarray
             ) -> np.ndarray:
    """(K, 2) the extent of the returns of each detection ``js`` (K,) along the axes of
    the box at ``xp`` (K, 2) turned by ``theta`` (K,); every js has returns."""
    q, starts, _ = _own_coords(dets, js, xp, theta)
    return np.maximum.reduceat(q, starts, axis=0) - np.minimum.reduceat(q, starts, axis=0)


def _own_coords(dets: Detections, js: np.ndarray, xp: np.ndarray, theta: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The returns of each detection ``js`` (K,) in the axes of the box at ``xp`` (K, 2)
    turned by ``theta`` (K,), detection after detection; where each detection's start;
    the returns' indices in ``dets.xy``."""
    cnt = dets.clusters.counts[js]
    idx = cluster_rows(dets, js)
    q = box_coords_pairs(dets.xy[idx], xp, theta, np.repeat(np.arange(js.size), cnt))
    return q, np.cumsum(cnt) - cnt, idx


def _pairs(dets: Detections, lab: np.ndarray, js: np.ndarray, xp: np.ndarray,
           theta: np.ndarray, is_c: np.ndarray, radius: np.ndarray, size: np.ndarray,
           margin: np.ndarray):
    """The (return, outline) pairs ``clip_to_own`` needs: each of the K outlines
    (detections ``js``, prediction ``xp`` (K, 2)) with its own returns and with those
    within its circumradius plus twice the margin of its centre placed on them; no other
    return can be inside an outline or on it. Returns the pairs' return and outline
    indices (P,), the own returns' interval in each box's axes about the prediction (K, 2)
    twice, and the least shift that puts them inside (K, 2)."""
    cnt = dets.clusters.counts[js]
    q, starts, idx = _own_coords(dets, js, xp, theta)
    lo, hi = np.minimum.reduceat(q, starts, axis=0), np.maximum.reduceat(q, starts, axis=0)
    # the least shift (box axes) that puts the own returns inside the outline
    h = np.where(is_c[:, None], radius[:, None], 0.5 * size)
    a, b = hi - h, lo + h
    o = np.where(a <= b, np.clip(0.0, a, b), 0.5 * (lo + hi))
    o = np.where(is_c[:, None], 0.0, o)                         # (circles: the fit's centre)
    c, sn = np.cos(theta), np.sin(theta)
    centre = xp + np.stack([c * o[:, 0] - sn * o[:, 1], sn * o[:, 0] + c * o[:, 1]], 1)
    reach = np.where(is_c, radius, 0.5 * np.hypot(size[:, 0], size[:, 1])) + 2.0 * margin
    pn, pk = near_pairs(dets, centre, reach)
    # and the own returns (a pair twice changes no maximum, minimum or "any")
    pn = np.concatenate([pn, idx])
    pk = np.concatenate([pk, np.repeat(np.arange(js.size), cnt)])
    return pn, pk, lo, hi, o


def box_coords_pairs(pts: np.ndarray, centre: np.ndarray, theta: np.ndarray,
                     k: np.ndarray) -> np.ndarray:
    """(P, 2) points ``pts`` (P, 2) in the axes of box ``k`` (P,) of boxes (centre (K, 2),
    theta (K,)): the pairs' form of ``box_coords``."""
    rel = pts - centre[k]
    c, s = np.cos(theta)[k], np.sin(theta)[k]
    out = np.empty(rel.shape)
    out[:, 0] = rel[:, 0] * c + rel[:, 1] * s
    out[:, 1] = rel[:, 1] * c - rel[:, 0] * s
    return out


def clip_to_own(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
                xp: np.ndarray, margin: np.ndarray, large_extent: float, view=None,
                rigid_min_extent: float = 0.0, min_cut: float = 0.0, thin_frac: float = 0.5
                ) -> np.ndarray:
    """Cut the remembered extent of tracks ``rows`` (S,), paired with detections ``js``,
    where it holds returns of other detections or lies in the free space of ``view``
    (deeper inside than ``margin`` (S,)); written into ``tab`` (``radius``, ``size``).
    Returns (S,) True where cut (the caller re-anchors those tracks at their measured
    centre: the reference point moved, not the obstacle).

    The remembered outline is placed at the predicted centre ``xp`` (S, 2), moved by the
    least that puts the own returns inside it (a prediction that lags is not a refuted
    extent). In a box's axes, a foreign return or a free sample point beyond the own
    returns' interval on one side (by more than the margin; the axis and side where it is
    farthest out) cuts that side to end the margin short of the nearest of them, but not
    inside the own returns, and only by more than ``min_cut`` of the side; a side is never
    lengthened, nor the depth of a box seen as a face (the axis nearer the line of sight,
    its own returns thinner than ``thin_frac`` of it). A circle that holds one takes the
    own cluster's radius (its circle fit, or half its larger side), never a larger one.
    Walls (boxes longer than ``large_extent``) keep their union of views; what is smaller
    than ``rigid_min_extent`` (people) has no memory of hidden parts to cut."""
    S = rows.size
    cut = np.zeros(S, bool)
    if S == 0 or dets.xy.shape[0] == 0:
        return cut
    is_c = tab["score"][rows] > 0
    radius, size, theta = tab["radius"][rows], tab["size"][rows], tab["theta"][rows]
    ext = np.where(is_c, 2.0 * radius, size[:, 0])
    ok_t = (ext <= large_extent) & (ext >= rigid_min_extent) & (dets.clusters.counts[js] > 0)
    if not ok_t.any():
        return cut
    k = flatnonzero(ok_t)
    # only an outline larger than its own returns (by the margin) can be cut: the cut never
    # goes inside them, and a box side is cut only below its length less the margin, a
    # circle only below its radius less the margin and above its own cluster's radius
    th0 = np.where(is_c[k], 0.0, theta[k])
    span = own_span(dets, js[k], xp[k], th0)
    r_own0 = np.where(dets.is_circle[js[k]], dets.radius[js[k]],
                      0.5 * np.maximum(dets.length[js[k]], dets.width[js[k]]))
    can = np.where(is_c[k], (np.maximum(r_own0, 0.5 * span.max(axis=1))
                             < radius[k] - margin[k]),
                   (span < size[k] - margin[k][:, None]).any(axis=1))
    k = k[can]
    if not k.size:
        return cut
    rows_k, js_k, m, kc = rows[k], js[k], margin[k], is_c[k]
    rad_k, size_k, th_k = radius[k], size[k], np.where(is_c[k], 0.0, theta[k])
    lab = point_labels(dets)
    # per (return, outline) pair, not every return against every outline
    pn, pk, lo, hi, o = _pairs(dets, lab, js_k, xp[k], th_k, kc, rad_k, size_k, m)
    q = box_coords_pairs(dets.xy[pn], xp[k], th_k, pk) - o[pk]   # (P, 2)
    lo, hi = lo - o, hi - o
    own = lab[pn] == js_k[pk]
    foreign = (lab[pn] >= 0) & ~own
    oq = box_coords(dets.origin[None], xp[k], th_k)[0] - o     # the sensor, same axes
    hold = foreign & held(q[None], kc[pk], rad_k[pk], size_k[pk], m[pk], oq[pk])[0]
    h = np.where(kc[:, None], rad_k[:, None], 0.5 * size_k)
    if view is not None:
        # sample points of the outline (deeper inside than the margin) in free space
        hs = np.maximum(h - m[:, None], 0.0)
        g_box = _GRID[:, None, :] * hs[None]                     # (25, K, 2)
        g_c = _RING[:, None, :] * hs[None, :, :1]                 # (9, K, 2)
        pad = np.zeros((g_box.shape[0] - g_c.shape[0], k.size, 2))
        g = np.where(kc[None, :, None], np.concatenate([g_c, pad]), g_box)
        c, sn = np.cos(th_k), np.sin(th_k)
        gw = g + o[None]
        wx = xp[k][None, :, 0] + c * gw[..., 0] - sn * gw[..., 1]
        wy = xp[k][None, :, 1] + sn * gw[..., 0] + c * gw[..., 1]
        fr = free_in_view(view, np.stack([wx, wy], -1), m[None, :])
        if kc.any():
            fr[g_c.shape[0]:, kc] = False                        # the circles' padding
        q = np.concatenate([q, g.reshape(-1, 2)])
        pk = np.concatenate([pk, np.tile(np.arange(k.size), g.shape[0])])
        hold = np.concatenate([hold, fr.reshape(-1)])
    K = k.size
    has = np.bincount(pk[hold], minlength=K) > 0
    if not has.any():
        return cut
    ex = np.concatenate([lo[pk] - q, q - hi[pk]], axis=1)        # (P, 4)
    best = ex.argmax(axis=1)
    ok = hold & (ex.max(axis=1) > m[pk])
    side = np.stack([np.bincount(pk[ok & (best == i)], minlength=K) > 0 for i in range(4)],
                    axis=1)                                      # (K, 4)
    # never the depth of a box seen as a face (the axis nearer the line of sight, its own
    # returns thinner than thin_frac of it): what lies behind a visible face is not seen
    depth = np.abs(oq[:, 0]) >= np.abs(oq[:, 1])
    deep_ax = np.stack([depth, ~depth], axis=1) & (hi - lo < thin_frac * size_k)
    side &= ~np.concatenate([deep_ax, deep_ax], axis=1)
    # circles: the own cluster's radius
    r_own = np.where(dets.is_circle[js_k], dets.radius[js_k],
                     0.5 * np.maximum(dets.length[js_k], dets.width[js_k]))
    new_r = np.minimum(rad_k, np.maximum(r_own, 0.5 * (hi - lo).max(axis=1)))
    circ_cut = kc & (np.bincount(pk[ok], minlength=K) > 0) & (
        new_r < np.minimum(rad_k - m, (1.0 - min_cut) * rad_k))
    # boxes: a side that holds foreign returns ends the margin short of the nearest of
    # them, but not inside the own returns; never lengthened
    hb = 0.5 * size_k
    big = 1e300
    near_lo = np.full((K, 2), -big)
    near_hi = np.full((K, 2), big)
    for i in range(2):
        sel = ok & (best == i)
        np.maximum.at(near_lo[:, i], pk[sel], q[sel, i])
        sel = ok & (best == i + 2)
        np.minimum.at(near_hi[:, i], pk[sel], q[sel, i])
    near_lo += m[:, None]
    near_hi -= m[:, None]
    lo_n = np.where(side[:, :2], np.minimum(lo, near_lo), np.minimum(-hb, lo))
    hi_n = np.where(side[:, 2:], np.maximum(hi, near_hi), np.maximum(hb, hi))
    new_s = np.minimum(hi_n - lo_n, size_k)
    box_cut = ~kc & side.any(axis=1) & (
        (new_s < np.minimum(size_k - m[:, None], (1.0 - min_cut) * size_k)).any(axis=1))
    if circ_cut.any():
        tab["radius"][rows_k[circ_cut]] = new_r[circ_cut]
        tab["size"][rows_k[circ_cut]] = 2.0 * new_r[circ_cut, None]
    if box_cut.any():
        sz = new_s[box_cut]
        # the longer side first
        swap = sz[:, 1] > sz[:, 0]
        th = th_k[box_cut]
        turned = np.mod(th + 1.5 * np.pi, 2.0 * np.pi) - np.pi      # th + pi/2, wrapped
        tab["theta"][rows_k[box_cut]] = np.where(swap, turned, th)
        sz = np.where(swap[:, None], sz[:, ::-1], sz)
        tab["size"][rows_k[box_cut]] = sz
        tab["radius"][rows_k[box_cut]] = 0.5 * np.hypot(sz[:, 0], sz[:, 1])
    cut[k] = circ_cut | box_cut
    return cut


def crowded(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
            xp_all: np.ndarray, margin: np.ndarray) -> np.ndarray:
    """(S,) whether detection ``js`` (paired with track ``rows``) has a return inside the
    outline of another track (at its prediction ``xp_all`` (T, 2), deeper than ``margin``
    (S,)): the cluster holds more than its track."""
    S, T = rows.size, tab.size
    out = np.zeros(S, bool)
    if S == 0 or T < 2 or dets.xy.shape[0] == 0:
        return out
    pair = np.full(dets.k, -1, np.intp)        # the pair of each detection (-1: none)
    pair[js] = np.arange(S)
    lab = point_labels(dets)
    pp = np.where(lab >= 0, pair[np.maximum(lab, 0)], -1)
    sel = flatnonzero(pp >= 0)
    if not sel.size:
        return out
    s = pp[sel]
    is_c = tab["score"] > 0
    # the (return, track) pairs within the track's circumradius of its centre (nothing
    # farther is inside it), not its own
    radius, size = tab["radius"], tab["size"]
    reach = np.where(is_c, radius, 0.5 * np.hypot(size[:, 0], size[:, 1]))
    pn, pt = near_pairs(dets, xp_all, reach, of=np.asarray(js, np.intp))
    ps = pp[pn]                                  # the pair of each return
    keep = pt != rows[ps]                        # not its own track
    pn, pt, ps = pn[keep], pt[keep], ps[keep]
    if not pn.size:
        return out
    q = box_coords_pairs(dets.xy[pn], xp_all, np.where(is_c, 0.0, tab["theta"]), pt)
    # inside, deeper than the margin (a cluster along another track's visible face grew
    # no side either, but its centre stayed the whole cluster's: measured worse)
    hold = inside(q[None], is_c[pt], radius[pt], size[pt], margin[ps])[0]
    out[ps[hold]] = True
    return out
