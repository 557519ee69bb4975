"""Float arrays as packed bytes on the wire (shared/packed.py): from PACK_MIN_VALUES values
on, the same float64 bits back; shorter ones as lists; either form read at any size; and
malformed packed arrays dropped and counted."""
from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from shared import codec, messages as m
from shared.bus import MemoryHub
from shared.packed import PACK_MIN_VALUES, packed_fields
from shared.topics import OBSTACLES, SCAN
from shared.trusted_rows import Rows, array_of, floats, rows

EDGE = [np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308, 0.0, 1e-300]


def scan(ranges) -> m.LaserScan:
    n = len(ranges)
    return m.LaserScan(stamp=1.0, seq=3, angle_min=-1.0, angle_max=-1.0 + (n - 1) * 0.01,
                       angle_increment=0.01, range_min=0.0, range_max=30.0, ranges=ranges,
                       pose=m.Pose2D(x=1.0, y=2.0))


def wire(msg) -> dict:
    return msgpack.unpackb(codec.encode(msg), raw=False)


def test_the_packed_fields_are_declared_in_the_messages():
    assert set(packed_fields(m.LaserScan)) == {"ranges", "intensities"}
    assert set(packed_fields(m.ObstacleList)) == {"static_points", "static_segments"}
    assert packed_fields(m.VelocityCommand) == {}


@pytest.mark.parametrize("n", [1, 360, PACK_MIN_VALUES - 1, PACK_MIN_VALUES, 4000])
def test_ranges_round_trip_bit_for_bit(n):
    a = np.random.default_rng(n).uniform(0.0, 30.0, n)
    a[: min(n, len(EDGE))] = np.abs(EDGE[: min(n, len(EDGE))])      # inf, nan, subnormal, max
    for ranges in (floats(a), a.tolist()):                            # a core's Rows, a list
        msg = scan(ranges)
        w = wire(msg)["ranges"]
        if n >= PACK_MIN_VALUES:
            assert w["dtype"] == "<f8" and w["shape"] == [n]
            assert w["data"] == a.astype("<f8").tobytes()
        else:
            assert type(w) is list and len(w) == n                      # short: the list form
        back = codec.decode(SCAN, codec.encode(msg))
        assert type(back.ranges) is (Rows if n >= PACK_MIN_VALUES else list)
        assert len(back.ranges) == n
        assert array_of(back.ranges).tobytes() == a.tobytes()          # nan's bits included
        assert np.array_equal(np.asarray(list(back.ranges)), a, equal_nan=True)


@pytest.mark.parametrize("n", [1, 17, 300])
def test_a_packed_array_of_any_size_is_read(n):
    a = np.random.default_rng(n).uniform(0.0, 30.0, n)
    a[: min(n, len(EDGE))] = np.abs(EDGE[: min(n, len(EDGE))])
    d = scan(a.tolist()).model_dump()
    d["ranges"] = packed(a)
    back = codec.decode(SCAN, msgpack.packb(d, use_bin_type=True))
    assert type(back.ranges) is Rows and array_of(back.ranges).tobytes() == a.tobytes()


@pytest.mark.parametrize("n", [1, 300, PACK_MIN_VALUES // 2, 2000])
def test_static_points_and_segments_round_trip(n):
    rng = np.random.default_rng(n)
    pts = rng.normal(size=(n, 2)) * 10.0 ** rng.integers(-300, 300, (n, 2))
    seg = rng.normal(size=(n, 4))
    for p, s in ((rows(pts), rows(seg)), (pts.tolist(), seg.tolist())):
        msg = m.ObstacleList(stamp=1.0, seq=4, static_points=p, static_segments=s)
        w = wire(msg)
        for name, c in (("static_points", 2), ("static_segments", 4)):
            if n * c >= PACK_MIN_VALUES:
                assert w[name]["shape"] == [n, c]
            else:
                assert w[name] == (pts if c == 2 else seg).tolist()
        back = codec.decode(OBSTACLES, codec.encode(msg))
        assert back == msg
        assert array_of(back.static_points).tobytes() == pts.tobytes()
        assert array_of(back.static_segments).tobytes() == seg.tobytes()
        assert back.static_points[0] == pts[0].tolist()                  # rows are lists


def test_empty_and_ragged_arrays_keep_the_list_form():
    msg = m.ObstacleList(stamp=1.0, static_points=[], static_segments=[[1.0, 2.0, 3.0]])
    w = wire(msg)
    assert w["static_points"] == [] and w["static_segments"] == [[1.0, 2.0, 3.0]]
    assert codec.decode(OBSTACLES, codec.encode(msg)) == msg


def test_the_old_list_form_and_float32_are_read():
    old = scan([1.0, 2.5, math.inf]).model_dump()
    back = codec.decode(SCAN, msgpack.packb(old))                    # a publisher of before
    assert back.ranges == [1.0, 2.5, math.inf]
    f32 = np.array([1.1, 2.2, np.inf], np.float32)
    old["ranges"] = {"dtype": "<f4", "shape": [3], "data": f32.tobytes()}
    back = codec.decode(SCAN, msgpack.packb(old))
    assert back.ranges == f32.astype(np.float64).tolist()


def packed(a, dtype="<f8", **over) -> dict:
    d = {"dtype": dtype, "shape": list(np.shape(a)), "data": np.asarray(a, dtype).tobytes()}
    return {**d, **over}


BAD_SCANS = {
    "dtype": packed([1.0, 2.0, 3.0], ">f8"),
    "int dtype": {"dtype": "<i8", "shape": [3], "data": bytes(24)},
    "size": packed([1.0, 2.0, 3.0], data=bytes(16)),
    "shape": packed([1.0, 2.0, 3.0], shape=[3, 1]),
    "shape type": packed([1.0, 2.0, 3.0], shape="3"),
    "data type": packed([1.0, 2.0, 3.0], data="abc"),
    "keys": {"dtype": "<f8", "shape": [3]},
    "extra key": packed([1.0, 2.0, 3.0], order="C"),
    "negative": packed([1.0, -2.0, 3.0]),
    "beams": packed([1.0, 2.0]),                 # the angles say 3 beams (+-1 allowed: 1)
}


@pytest.mark.parametrize("case", sorted(BAD_SCANS))
def test_a_malformed_packed_scan_is_dropped_and_counted(case):
    d = scan([1.0, 2.0, 3.0]).model_dump()
    d["ranges"] = BAD_SCANS[case]
    if case == "beams":
        d["angle_max"] = d["angle_min"] + 3 * d["angle_increment"]
    hub = MemoryHub()
    tx, rx = hub.bus(name="tx"), hub.bus(name="rx")
    got = []
    rx.subscribe(SCAN, got.append)
    tx.publisher(SCAN).put_bytes(msgpack.packb(d, use_bin_type=True))
    tx.publisher(SCAN).put(scan([1.0, 2.0, 3.0]))                    # a good one after it
    rx.drain()
    st = rx.stats.topics[SCAN.key()]
    assert st.malformed == {"validation": 1} and st.handled == 1
    assert "range" in rx.stats.last_error                         # names the field or its rule
    assert len(got) == 1 and got[0].ranges == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_static_points_are_refused_packed_as_listed(value):
    pts = np.array([[1.0, 2.0], [value, 3.0]])
    d = m.ObstacleList(stamp=1.0).model_dump()
    for form in (packed(pts), pts.tolist()):
        d["static_points"] = form
        with pytest.raises(codec.DecodeError) as exc:
            codec.decode(OBSTACLES, msgpack.packb(d, use_bin_type=True))
        assert exc.value.reason == "validation" and "static_points" in str(exc.value)
    d["static_points"] = packed(np.zeros((2, 3)))                    # rows of 3, not [x, y]
    with pytest.raises(codec.DecodeError, match="static_points"):
        codec.decode(OBSTACLES, msgpack.packb(d, use_bin_type=True))
