"""Rows packed straight from their arrays (shared/trusted_rows.py): the codec's bytes are
msgpack's bytes of the same lists (for a field declared packed, shared/packed.py: the
packed map of the same values), whatever the number of rows, their values or what was
done to the message since."""
from __future__ import annotations

import copy
import pickle

import msgpack
import numpy as np
import pytest

from shared import codec
from shared.messages import ObstacleList, Pose2D, TrackedObstacle
from shared.topics import OBSTACLES
from shared.trusted import trusted
from shared.trusted_rows import Rows, array_of, floats, kept_array, packed, rows
from shared.packed import PACK_MIN_VALUES
from tests.test_codec import dumped


def plain_bytes(msg) -> bytes:
    """The codec's bytes before rows were packed from arrays: msgpack walking the lists."""
    return msgpack.packb(msg, use_bin_type=True, default=codec._plain)


def message(points: np.ndarray, segments: np.ndarray, tracks: int = 2) -> ObstacleList:
    obs = [TrackedObstacle(id=i, x=1.0 * i, y=-2.0, radius=0.5) for i in range(tracks)]
    return trusted(ObstacleList, {
        "stamp": 1.5, "seq": 7, "run": "r1", "unit": "cm", "classifier": "kalman",
        "sensor_pose": Pose2D(x=1.0, y=2.0, theta=0.1), "range_max": 25.0,
        "fov": [-3.1, 3.1], "obstacles": obs, "static_points": rows(points),
        "static_sigma": 0.01, "static_segments": rows(segments)})


@pytest.mark.parametrize("n", [0, 1, 15, 16, 17, 300, 65535, 65536])
def test_rows_are_packed_as_msgpack_packs_their_lists(n):
    rng = np.random.default_rng(n)
    pts = rng.normal(size=(n, 2)) * 10.0 ** rng.integers(-300, 300, (n, 2))
    seg = rng.normal(size=(max(n - 1, 0), 4))
    if n > 3:
        pts[:4, 0] = [-0.0, 0.0, 5e-324, -1.7976931348623157e308]   # signs, subnormal, max
    for a in (pts, seg):
        r = rows(a)
        assert isinstance(r, list) and r == a.tolist()
        assert packed(r) == msgpack.packb(a.tolist())
    msg = message(pts, seg)
    assert codec.encode(msg) == dumped(msg)
    back = codec.decode(OBSTACLES, codec.encode(msg))
    assert back == msg and back.model_dump() == msg.model_dump()
    packed_form = 2 * n >= PACK_MIN_VALUES
    assert type(back.static_points) is (Rows if packed_form else list)   # keeps its array
    if packed_form:
        assert array_of(back.static_points).tobytes() == pts.tobytes()


def test_rows_of_strided_or_other_arrays():
    """A column slice, Fortran order, a big-endian array: the same bytes; arrays that are
    not (N, C <= 15) float64 are packed as their lists."""
    a = np.arange(40, dtype=float).reshape(10, 4)
    for arr in (a[:, 1:3], np.asfortranarray(a), a.astype(">f8"), a[::2]):
        assert packed(rows(arr)) == msgpack.packb(arr.tolist())
    assert packed(rows(np.arange(6, dtype=np.float32).reshape(3, 2))) is None
    assert packed(rows(np.zeros((2, 16)))) is None
    assert packed([[1.0, 2.0]]) is None


def test_a_changed_message_is_packed_from_what_it_holds():
    pts, seg = np.arange(20.0).reshape(10, 2), np.arange(16.0).reshape(4, 4)
    msg = message(pts, seg)
    moved = msg.model_copy(update={"static_points": [[9.0, 9.0]], "seq": 8})
    assert codec.encode(moved) == dumped(moved)
    assert codec.decode(OBSTACLES, codec.encode(moved)).static_points == [[9.0, 9.0]]
    msg.static_segments.append([1.0, 2.0, 3.0, 4.0])     # not to be done, still right
    assert codec.encode(msg) == dumped(msg)
    assert codec.decode(OBSTACLES, codec.encode(msg)).static_segments[-1] == [1.0, 2.0, 3.0, 4.0]
    for other in (copy.deepcopy(msg), pickle.loads(pickle.dumps(msg)), msg.model_copy()):
        assert other == msg and codec.encode(other) == dumped(msg)


def test_rows_in_a_validated_message_are_checked_lists():
    pts = np.arange(6.0).reshape(3, 2)
    msg = ObstacleList(stamp=0.0, static_points=rows(pts))
    assert msg.static_points == pts.tolist() and type(msg.static_points) is list
    assert codec.encode(msg) == dumped(msg)
    assert Rows is not list and not isinstance([], Rows)
    bad = pts.copy()
    bad[1, 0] = np.nan                                   # the schema's rule: finite
    with pytest.raises(ValueError, match="finite"):
        ObstacleList(stamp=0.0, static_points=rows(bad))


@pytest.mark.parametrize("n", [0, 1, 15, 16, 720, 65536])
def test_floats_are_packed_as_msgpack_packs_their_list(n):
    rng = np.random.default_rng(n)
    a = rng.uniform(0.0, 30.0, n)
    if n >= 6:
        a[:6] = [np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308]
    r = floats(a)
    assert isinstance(r, list) and len(r) == n
    assert packed(r) == msgpack.packb(a.tolist())
    assert array_of(r) is a


def test_array_of_a_list_or_a_changed_rows_is_a_fresh_array():
    a = np.arange(10.0)
    for value in ([0.0, 1.5, 2.0], floats(a[::2]), floats(a.astype(">f8")), floats(a)[:3]):
        got = array_of(value)
        assert got.dtype == np.float64 and got.tolist() == list(value)
    changed = floats(a.copy())
    changed.append(11.0)                                  # not to be done, still right
    assert array_of(changed).tolist() == changed and packed(changed) is None
    assert array_of(floats(a[::2])) is not a


def test_a_sensed_scan_keeps_its_ranges_and_the_tracker_reads_them():
    """The sensing core's trusted scan holds its readings as Rows: packed from them (the
    bytes of the list), and the tracker's points of it are those of the decoded scan."""
    from services.sensing.core import SensingCore
    from services.tracking.segmentation import scan_points
    from services.world.core import WorldCore
    from shared.scenario import load_scenario
    from shared.topics import SCAN
    from tests.bench.bench_evaluation import ROOT
    sc = load_scenario(ROOT / "deploy" / "scenarios" / "dynamic45.yaml")
    world = WorldCore(sc, 1)
    sensing = SensingCore(sc.sensor, seed=1)
    scan = sensing.scan(world.truth())
    assert type(scan.ranges) is Rows and len(scan.ranges) > 100
    payload = codec.encode(scan)
    assert payload == dumped(scan)
    back = codec.decode(SCAN, payload)
    assert back == scan
    assert type(back.ranges) is (Rows if len(scan.ranges) >= PACK_MIN_VALUES else list)
    a, b = scan_points(scan), scan_points(back)
    for f in ("xy", "r", "a", "beam", "view"):
        assert getattr(a, f).tobytes() == getattr(b, f).tobytes()


def test_many_fields_around_rows():
    """A model of 40 fields (a map 16 header, runs of 16 and more plain fields between
    rows): the bytes msgpack gives of its plain lists."""
    from pydantic import BaseModel, create_model
    spec = {f"f{i}": (float, 0.5 * i) for i in range(36)}
    spec.update({"a": (list, []), "b": (list, []), "c": (list, []), "nested": (Pose2D, None)})
    M = create_model("Wide", __base__=BaseModel, **spec)
    m = trusted(M, {"a": rows(np.ones((3, 2))), "b": floats(np.arange(20.0)),
                    "nested": Pose2D(x=1.0, y=2.0), "c": rows(np.zeros((0, 4)))})
    assert type(m.a) is Rows and type(m.b) is Rows
    assert codec.encode(m) == plain_bytes(m)
    ordered = trusted(M, {"nested": Pose2D(x=1.0, y=2.0), "c": rows(np.zeros((17, 4))),
                          "a": floats(np.ones(1))})
    assert codec.encode(ordered) == plain_bytes(ordered)


def test_a_planner_reads_kept_rows_as_their_array():
    """The planner's reading of static rows (``obstacles._pairs``): a copy of a Rows'
    array, the same values and shape as reading the list; a plain or changed list read
    as before."""
    from services.planner.obstacles import _pairs
    a = np.random.default_rng(1).normal(size=(40, 4))
    for k, arr in ((4, a), (2, np.ascontiguousarray(a[:, :2])), (2, np.zeros((0, 2)))):
        r = rows(arr)
        got, want = _pairs(r, k), _pairs(list(r), k)
        assert got.shape == want.shape and got.tobytes() == want.tobytes()
        assert got is not arr and not np.shares_memory(got, arr)
    changed = rows(a)
    changed.pop()
    assert _pairs(changed, 4).tolist() == changed
    assert kept_array([[1.0, 2.0]]) is None and kept_array(changed) is None


def test_a_rows_changed_in_place_is_packed_as_it_is_now():
    """Editing the list itself lets its array go: the codec packs the edited values, and
    array_of reads them, not the array it was made from."""
    import msgpack

    from shared.trusted_rows import array_of, floats, packed, rows

    a = np.array([1.0, 2.0, 3.0])
    for edit in (lambda r: r.__setitem__(0, 9.0), lambda r: r.append(4.0),
                 lambda r: r.sort(reverse=True), lambda r: r.pop(),
                 lambda r: r.__delitem__(slice(0, 1)), lambda r: r.extend([5.0])):
        r = floats(a.copy())
        assert packed(r) == msgpack.packb(r.copy())
        edit(r)
        assert packed(r) is None
        assert np.array_equal(array_of(r), np.asarray(list(r), float))
    p = rows(np.array([[1.0, 2.0], [3.0, 4.0]]))
    p[1] = [7.0, 8.0]
    assert packed(p) is None and array_of(p).tolist() == [[1.0, 2.0], [7.0, 8.0]]
