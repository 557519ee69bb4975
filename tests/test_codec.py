"""shared/codec.py's encoder: the bytes of ``model_dump`` without building the dump (the
float array fields declared packed as their packed maps, shared/packed.py)."""
from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from shared import codec, messages as m
from shared.packed import PACK_MIN_VALUES, packed_fields
from shared.topics import OBSTACLES, TOPICS
from shared.trusted import trusted
from tests.test_contract import sample_messages


def dumped(msg) -> bytes:
    """The layout the README states: msgpack of ``model_dump(mode="python")``, a packed
    field of PACK_MIN_VALUES values or more as {dtype: "<f8", shape, data: little-endian
    float64 bytes}."""
    d = msg.model_dump(mode="python")
    for name in packed_fields(type(msg)):
        a = np.array(d[name], "<f8")
        if a.size >= PACK_MIN_VALUES:
            d[name] = {"dtype": "<f8", "shape": list(a.shape), "data": a.tobytes()}
    return msgpack.packb(d, use_bin_type=True)


def test_every_sample_encodes_to_the_bytes_of_its_dump():
    for name, msg in sample_messages().items():
        assert codec.encode(msg) == dumped(msg), name
        back = codec.decode(TOPICS[name], codec.encode(msg))
        assert codec.encode(back) == dumped(back), name


def test_a_trusted_message_with_fields_out_of_order_keeps_the_field_order():
    fields = {"confirmed": True, "hits": 2, "age": 3, "approaching": False, "motion": "moving",
              "theta": 0.0, "width": 0.0, "length": 0.0, "radius": 1.0, "shape": "circle",
              "vel_cov": [1.0, 0.0, 0.0, 1.0], "pos_cov": [1.0, 0.0, 0.0, 1.0], "vy": 0.5,
              "vx": 0.0, "y": 2.0, "x": 1.0, "id": 7}
    ob = trusted(m.TrackedObstacle, fields)     # shared.trusted keeps the model's order;
    object.__setattr__(ob, "__dict__", dict(fields))   # a builder that kept the caller's
    assert list(ob.__dict__) != list(m.TrackedObstacle.model_fields)   # really out of order
    ol = trusted(m.ObstacleList, {"stamp": 1.0, "seq": 4, "obstacles": [ob],
                                  "static_points": [[1.0, 2.0], [3.0, 4.0]]})
    validated = m.ObstacleList(stamp=1.0, seq=4, obstacles=[m.TrackedObstacle(**fields)],
                               static_points=[[1.0, 2.0], [3.0, 4.0]])
    assert codec.encode(ol) == dumped(validated)     # the field order, as validated
    assert codec.decode(OBSTACLES, codec.encode(ol)) == validated


def test_numpy_values_encode_as_python_values():
    pts = np.arange(2.0 * PACK_MIN_VALUES).reshape(-1, 2)
    ol = trusted(m.ObstacleList, {"stamp": np.float64(1.5), "seq": np.int64(3),
                                  "static_points": np.array([[1.0, 2.0]]),
                                  "static_segments": pts.reshape(-1, 4),
                                  "fov": [np.float32(-1.0), 1.0]})
    back = msgpack.unpackb(codec.encode(ol))
    assert back["stamp"] == 1.5 and back["seq"] == 3 and back["static_points"] == [[1.0, 2.0]]
    assert back["static_segments"]["shape"] == [PACK_MIN_VALUES // 2, 4]
    assert np.frombuffer(back["static_segments"]["data"], "<f8").tolist() == pts.ravel().tolist()
    assert back["fov"] == [-1.0, 1.0]


def test_health_with_nested_models_in_dicts_encodes_as_dumped():
    h = m.Health(service="tracking", robot="r1", pid=1, host="h", uptime_s=1.0, wall_time_s=2.0,
                 topics={"goanav/r1/scan": m.TopicHealth(received=3)},
                 extra={"inf": math.inf, "list": [1, 2]})
    assert codec.encode(h) == dumped(h)


def test_what_msgpack_cannot_carry_is_a_type_error():
    ev = m.Event(stamp=1.0, kind="info", source="test", data={"when": object()})
    with pytest.raises(TypeError):
        codec.encode(ev)
