"""Re-identification (``reid.py``): a track confirmed where a lost object would be by now
takes the lost object's id once confirmed; an object elsewhere, or seen together with it,
does not, and a track confirmed while the lost one still coasts keeps its own id."""
from __future__ import annotations

import numpy as np
import pytest

from services.tracking.core import TrackingParams
from services.tracking.tracker import MultiTracker

from .synth import circle_detections, cm_params

# (tracker settings, length scale, speed of the mover): metres without a robot (physical
# defaults), and the paper's cm scene (robot-relative: radius 1.5, max speed 5)
REGIMES = {
    "m": (lambda **kw: TrackingParams(**kw).resolved("m")[0].track_params(), 1.0, 0.5),
    "cm": (lambda **kw: cm_params(**kw).track_params(), 10.0, 2.0),
}


def drive(mt: MultiTracker, frames, dt: float = 0.1) -> list[list[tuple[int, bool]]]:
    """Step ``mt`` through ``frames`` (per scan: a list of (x, y) centres; radius and
    noise std are set by ``drive.radius`` / ``drive.std``); per scan the (id, confirmed)
    of every track."""
    out = []
    for k, cs in enumerate(frames):
        d = circle_detections(np.asarray(cs, float).reshape(-1, 2), drive.radius, drive.std)
        mt.step(d, k * dt, dt if k else 0.0, np.zeros(2), np.zeros(2))
        out.append(sorted((t.id, t.confirmed) for t in mt.tracks))
    return out


def mover(L: float, V: float, k: int) -> tuple[float, float]:
    """The mover's centre at scan k (10 Hz): along x at V from (2 L, L)."""
    return (2.0 * L + V * 0.1 * k, L)


def setup(regime: str, **kw):
    kw.setdefault("reid_scans", 30)                     # on (off by default)
    make, L, V = REGIMES[regime]
    drive.radius, drive.std = 0.1 * L, 0.01 * L
    return MultiTracker(make(**kw)), L, V


@pytest.mark.parametrize("regime", ["m", "cm"])
def test_a_mover_hidden_until_its_track_is_deleted_gets_its_id_back(regime):
    """Seen 12 scans, unseen 10 (its track deleted after delete_misses), seen again where
    it has gone by then: once confirmed, the new track has the first id. Off
    (reid_scans=0): a new id."""
    for reid, want in ((30, 0), (0, 1)):
        mt, L, V = setup(regime, reid_scans=reid)
        assert mt.p.delete_misses < 10
        seen = [True] * 12 + [False] * 10 + [True] * 6
        frames = [[mover(L, V, k)] if s else [] for k, s in enumerate(seen)]
        got = drive(mt, frames)
        assert got[11] == [(0, True)]
        assert got[21] == []                               # deleted while unseen
        assert got[-1] == [(want, True)]
        assert mt.stats["reidentified"] == (1 if reid else 0)


@pytest.mark.parametrize("regime", ["m", "cm"])
def test_a_track_keeps_its_new_id_until_it_is_confirmed(regime):
    """The lost id is taken at confirmation: the tentative track has its own id before,
    so a published confirmed id never changes."""
    mt, L, V = setup(regime)
    seen = [True] * 12 + [False] * 10 + [True] * 6
    got = drive(mt, [[mover(L, V, k)] if s else [] for k, s in enumerate(seen)])
    first = next(k for k in range(22, len(seen)) if got[k] and got[k][0][1])
    assert all(got[k] == [(1, False)] for k in range(22, first))
    assert got[first] == [(0, True)] and all(g == [(0, True)] for g in got[first:])


@pytest.mark.parametrize("regime", ["m", "cm"])
def test_an_object_beyond_the_gate_of_the_lost_one_gets_a_new_id(regime):
    """After the mover is lost, an object appears beyond the Euclidean gate (gate_distance
    plus the extents) of where the mover would be: a new object, a new id."""
    mt, L, V = setup(regime)
    off = 2.0 * (mt.p.gate_distance + 4.0 * drive.radius)
    frames = [[mover(L, V, k)] for k in range(12)] + [[]] * 10
    frames += [[(mover(L, V, k)[0], L + off)] for k in range(22, 28)]
    got = drive(mt, frames)
    assert got[-1] == [(1, True)] and mt.stats["reidentified"] == 0


@pytest.mark.parametrize("regime", ["m", "cm"])
def test_an_object_seen_beside_the_lost_one_is_another_object(regime):
    """A second object appears beside a standing one while that one is still seen, then
    the first vanishes: seen together, they are two objects; the second keeps its id."""
    mt, L, V = setup(regime)
    a, b = (2.0 * L, L), (2.0 * L + 3.0 * drive.radius, L)
    frames = [[a]] * 10 + [[a, b]] * 2 + [[b]] * 6
    got = drive(mt, frames)
    assert (1, True) in got[-1] and mt.stats["reidentified"] == 0


@pytest.mark.parametrize("regime", ["m", "cm"])
def test_a_track_confirmed_while_the_lost_one_coasts_keeps_its_id(regime):
    """A standing object that steps out of its track's Mahalanobis gate (a leg stepping
    off) gets a new track, confirmed while the standing one still coasts on its misses: it
    keeps its own id (a coasting track may be the object, hidden; a published confirmed
    id never changes), and the standing one is deleted after delete_misses."""
    mt, L, V = setup(regime)
    jump = 0.5 * mt.p.gate_distance                    # its first step, then walking at V
    xs = [2.0 * L] * 10 + [2.0 * L + jump + V * 0.1 * i for i in range(10)]
    got = drive(mt, [[(x, L)] for x in xs])
    assert (1, False) in got[10]                     # a new tentative track born there
    assert got[12] == [(0, True), (1, True)]
    assert got[-1] == [(1, True)] and mt.stats["reidentified"] == 0
