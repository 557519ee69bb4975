"""Fuzz of every decoder (hypothesis): ``codec.decode`` of every topic of the registry, and
of the health reply, raises nothing but ``DecodeError`` on garbage bytes, msgpack of wrong
shapes and mutated valid messages (wrong types, NaN / inf, huge arrays, missing parts,
other schema versions); what it accepts encodes back to the same bytes. Through a
MemoryHub bus, every rejection is counted by reason (decoder: ``malformed``; the handler's
seq rule: ``rejected``) and valid messages keep being delivered afterwards.

No timing is asserted; pytest-timeout stops a hang. The larger run (100 000 messages per
topic, with messages/s) is the benchmark ``tests/bench/bench_fuzz.py``.
"""
from __future__ import annotations

import collections
import math

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from shared import codec, messages as m
from shared.bus import MemoryHub, Rejected
from shared.topics import HEALTH, TOPICS

from .fuzzgen import (HUGE_SIZES, SPECIAL_FLOATS, SPECIAL_INTS, SeqGuard, del_path,
                      health_sample, pack, paths, samples, set_path, with_seq)

pytestmark = pytest.mark.timeout(120)

SAMPLES = samples()
NAMES = sorted(TOPICS)
FIELD_NAMES = sorted({k for s in SAMPLES.values() for k in s} | {"v", "x", "y"})
FUZZ = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**63), 2**64 - 1),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=16), st.binary(max_size=16),
    st.sampled_from(SPECIAL_FLOATS + SPECIAL_INTS))
keys = st.one_of(st.sampled_from(FIELD_NAMES), st.text(max_size=8), st.integers(-3, 3))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(keys, inner, max_size=5)), max_leaves=20)


@st.composite
def mutated(draw, sample: dict) -> dict:
    """``sample`` with one part replaced, removed, or its version or keys changed."""
    kind = draw(st.sampled_from(["replace", "special", "huge", "delete", "version", "extra"]))
    if kind == "version":
        return {**sample, "v": draw(st.one_of(st.integers(-3, 5), values))}
    if kind == "extra":
        return {**sample, draw(st.text(max_size=8)): draw(values)}
    path = draw(st.sampled_from(paths(sample)))
    if kind == "delete":
        return del_path(sample, path)
    if kind == "special":
        return set_path(sample, path, draw(st.sampled_from(SPECIAL_FLOATS + SPECIAL_INTS)))
    if kind == "huge":  # the 100 000-element arrays are in test_huge_arrays below
        return set_path(sample, path, [draw(scalars)] * draw(st.sampled_from(HUGE_SIZES[:2])))
    return set_path(sample, path, draw(values))


def decode_or_error(topic, payload: bytes):
    """The decoded message or the DecodeError; anything else raised fails the test."""
    try:
        return codec.decode(topic, payload)
    except codec.DecodeError as exc:
        assert exc.reason in {"too_large", "msgpack", "not_a_map", "version", "validation"}
        return exc


def assert_accepted_is_stable(topic, msg) -> None:
    """An accepted message is of the topic's model and survives a round trip unchanged."""
    assert type(msg) is topic.model
    again = codec.decode(topic, codec.encode(msg))
    assert codec.encode(again) == codec.encode(msg)


@pytest.mark.parametrize("name", NAMES)
@FUZZ
@given(data=st.binary(max_size=1024))
def test_garbage_bytes_give_only_decode_error(name, data):
    out = decode_or_error(TOPICS[name], data)
    if not isinstance(out, codec.DecodeError):
        assert_accepted_is_stable(TOPICS[name], out)


@pytest.mark.parametrize("name", NAMES)
@FUZZ
@given(obj=values)
def test_msgpack_of_wrong_shapes_gives_only_decode_error(name, obj):
    out = decode_or_error(TOPICS[name], pack(obj))
    if not isinstance(obj, dict):
        assert isinstance(out, codec.DecodeError)
        assert out.reason in ("not_a_map", "msgpack")
    elif not isinstance(out, codec.DecodeError):
        assert_accepted_is_stable(TOPICS[name], out)


@pytest.mark.parametrize("name", NAMES)
@FUZZ
@given(data=st.data())
def test_mutated_valid_messages_decode_or_give_decode_error(name, data):
    obj = data.draw(mutated(SAMPLES[name]))
    out = decode_or_error(TOPICS[name], pack(obj))
    if not isinstance(out, codec.DecodeError):
        assert_accepted_is_stable(TOPICS[name], out)


def _list_paths() -> list[tuple[str, tuple, str]]:
    cases = []
    for name in NAMES:
        for p in paths(SAMPLES[name]):
            node = SAMPLES[name]
            for k in p:
                node = node[k]
            if isinstance(node, list):
                cases += [(name, p, "copies"), (name, p, "wrong_type")]
    return cases


@pytest.mark.parametrize("name,path,fill", _list_paths(),
                         ids=lambda v: "/".join(map(str, v)) if isinstance(v, tuple) else str(v))
def test_huge_arrays_of_100000_elements(name, path, fill):
    """Every array field of every topic, with 100 000 copies of a valid element or of nil
    (no array element may be nil): a message or a DecodeError (too_large above 16 MiB)."""
    node = SAMPLES[name]
    for k in path:
        node = node[k]
    elem = node[0] if (fill == "copies" and node) else (None if fill == "wrong_type" else 1.0)
    out = decode_or_error(TOPICS[name], pack(set_path(SAMPLES[name], path, [elem] * 100_000)))
    if fill == "wrong_type":
        assert isinstance(out, codec.DecodeError)
    elif not isinstance(out, codec.DecodeError):
        assert type(out) is TOPICS[name].model


def test_a_valid_scan_of_100000_beams_is_accepted():
    n = 100_000
    inc = 2 * math.pi / n
    scan = {**SAMPLES["scan"], "angle_min": -math.pi, "angle_increment": inc,
            "angle_max": -math.pi + (n - 1) * inc, "ranges": [1.0] * n, "intensities": []}
    msg = codec.decode(TOPICS["scan"], pack(scan))
    assert len(msg.ranges) == n


def test_oversized_payload_is_refused_before_parsing():
    with pytest.raises(codec.DecodeError) as info:
        codec.decode(TOPICS["scan"], b"\x00" * (codec.MAX_PAYLOAD_BYTES + 1))
    assert info.value.reason == "too_large"


def test_deeply_nested_msgpack_gives_decode_error():
    for payload in (b"\x91" * 200_000 + b"\xc0", b"\x81\xa1a" * 100_000 + b"\xc0",
                    b"\xdd\xff\xff\xff\xff", b"\xdf\xff\xff\xff\xff"):
        for topic in TOPICS.values():
            assert decode_or_error(topic, payload).reason == "msgpack"


@FUZZ
@given(data=st.data())
def test_health_reply_decoder(data):
    """What ``goanav status`` decodes: the Health reply (garbage, shapes, mutations)."""
    sample = health_sample()
    payload = data.draw(st.one_of(st.binary(max_size=512), values.map(pack),
                                  mutated(sample).map(pack)))
    try:
        h = codec.decode_as(m.Health, payload, HEALTH.name, m.SCHEMA_VERSION)
    except codec.DecodeError:
        return
    assert codec.decode_as(m.Health, codec.encode(h)) == h


# ------------------------------------------------------------------ through the bus
@st.composite
def stream(draw, name: str) -> list[bytes]:
    """A mix of garbage, wrong shapes, mutations and valid messages whose seq and stamp
    repeat and go backwards."""
    sample = SAMPLES[name]
    valid = st.tuples(st.integers(0, 8), st.integers(0, 8)).map(
        lambda t: pack(with_seq(sample, t[0], t[1] * 0.1)))
    item = st.one_of(st.binary(max_size=64), values.map(pack), mutated(sample).map(pack), valid)
    return draw(st.lists(item, min_size=1, max_size=25))


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_bus_counts_each_rejection_by_reason_and_keeps_delivering(name, data):
    payloads = data.draw(stream(name))
    topic = TOPICS[name]
    hub = MemoryHub()
    tx, rx = hub.bus(name="fuzzer"), hub.bus(name="consumer")
    guard, accepted = SeqGuard(), []

    def handler(msg):
        reason = guard.check(msg)
        if reason is not None:
            raise Rejected(reason, f"seq {msg.seq} stamp {msg.stamp}")
        accepted.append(msg)

    sub = rx.subscribe(topic, handler, depth=len(payloads) + 2)
    pub = tx.publisher(topic)
    for p in payloads:
        pub.put_bytes(p)
    rx.drain()

    # the oracle: the decoder's verdict on each payload, then the seq rule on what decodes
    malformed, rejected, oracle, want = collections.Counter(), collections.Counter(), SeqGuard(), 0
    for p in payloads:
        out = decode_or_error(topic, p)
        if isinstance(out, codec.DecodeError):
            malformed[out.reason] += 1
        elif (reason := oracle.check(out)) is not None:
            rejected[reason] += 1
        else:
            want += 1
    st_ = rx.stats.topics[sub.key]
    assert st_.received == len(payloads) and st_.stale_dropped == 0
    assert st_.malformed == dict(malformed)
    assert st_.rejected == dict(rejected)
    assert st_.handled == len(accepted) == want and st_.handler_errors == 0
    health = rx.health()
    assert health.malformed == dict(malformed) and health.rejected == dict(rejected)

    # and a valid, newer message still goes through
    top = max([msg.seq for msg in accepted] + [8, SAMPLES[name].get("seq", -1)]) + 1
    stamp = max([msg.stamp for msg in accepted] + [0.8, SAMPLES[name]["stamp"]]) + 1.0
    if top > 2**64 - 1:  # a valid seq of 2**64-1 was accepted: nothing newer fits msgpack
        pub.put_bytes(pack(with_seq(SAMPLES[name], 2**64 - 1, stamp)))
        assert rx.drain() == 1 and st_.rejected.get("duplicate_seq", 0) == \
            rejected["duplicate_seq"] + 1  # delivered to the handler, which refuses it
        return
    pub.put_bytes(pack(with_seq(SAMPLES[name], top, stamp)))
    assert rx.drain() == 1
    assert accepted and accepted[-1].seq == top and st_.handled == want + 1


def test_bus_survives_a_handler_that_raises_anything(hub):
    """Not a rejection: a handler bug is counted as a handler error, delivery goes on."""
    tx, rx = hub.bus(), hub.bus()
    got = []

    def handler(msg):
        if msg.seq == 1:
            raise KeyError("bug")
        got.append(msg.seq)

    sub = rx.subscribe(TOPICS["cmd"], handler)
    tx.publisher(TOPICS["cmd"]).put_bytes(msgpack.packb([1, 2]))
    for seq in (0, 1, 2):
        tx.publisher(TOPICS["cmd"]).put_bytes(pack(with_seq(SAMPLES["cmd"], seq, 0.1 * seq)))
    rx.drain()
    st_ = rx.stats.topics[sub.key]
    assert got == [0, 2] and st_.handler_errors == 1 and st_.malformed == {"not_a_map": 1}
    assert st_.rejected == {} and "KeyError" in rx.stats.last_error


def test_a_valid_huge_seq_is_delivered_and_then_every_older_one_is_refused(hub):
    """The schema accepts any seq >= -1 (up to 2**64-1 in msgpack): a consumer that keeps
    "newest seq" is then stuck until it resets (a world restart starts again at 0). The
    bus delivers everything; the refusals are counted by reason."""
    tx, rx = hub.bus(), hub.bus()
    guard = SeqGuard()

    def handler(msg):
        if (reason := guard.check(msg)) is not None:
            raise Rejected(reason)

    sub = rx.subscribe(TOPICS["cmd"], handler)
    for seq in (1, 2**64 - 1, 2, 0):
        tx.publisher(TOPICS["cmd"]).put_bytes(pack(with_seq(SAMPLES["cmd"], seq, 0.0)))
    assert rx.drain() == 4
    st_ = rx.stats.topics[sub.key]
    assert st_.handled == 2 and st_.rejected == {"out_of_order_seq": 2}


# ------------------------------------------------------------------ restart rule (SeqGate)
RESTART_GAP = 20


@pytest.mark.parametrize("name", [n for n in NAMES if "seq" in SAMPLES[n]])
@settings(max_examples=15, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data(), bogus=st.one_of(st.integers(0, 2**64 - 1), st.sampled_from(SPECIAL_INTS[1:])),
       start=st.integers(0, 50), n=st.integers(1, 10))
def test_after_a_huge_seq_a_normal_stream_is_handled_again_within_gap_plus_one(
        name, data, bogus, start, n):
    """The consumers' rule (shared.sequence.SeqGate) through a bus: fuzz, then one valid
    message with any seq (up to 2**64-1), then a normal stream start, start+1, ...: the
    stream is handled again after at most gap + 1 of its messages, every later message
    too, and every refusal is counted by reason (``seq_not_newer``)."""
    from shared.sequence import NOT_NEWER, REASON_NOT_NEWER, SeqGate

    before = data.draw(stream(name))
    hub = MemoryHub()
    tx, rx = hub.bus(name="fuzzer"), hub.bus(name="consumer")
    gate, accepted = SeqGate(gap=RESTART_GAP), []

    def handler(msg):
        if gate.admit(msg.seq, msg.stamp) == NOT_NEWER:
            raise Rejected(REASON_NOT_NEWER, f"seq {msg.seq}")
        accepted.append((msg.seq, msg.stamp))

    end = start + RESTART_GAP + 1 + n
    head = [*before, pack(with_seq(SAMPLES[name], bogus, 9.0))]
    normal = [pack(with_seq(SAMPLES[name], s, 10.0 + 0.1 * s)) for s in range(start, end)]
    sub = rx.subscribe(TOPICS[name], handler, depth=len(head) + len(normal) + 1)
    pub = tx.publisher(TOPICS[name])
    for p in head:
        pub.put_bytes(p)
    rx.drain()
    k = len(accepted)
    for p in normal:
        pub.put_bytes(p)
    rx.drain()
    st_ = rx.stats.topics[sub.key]
    assert st_.handler_errors == 0 and st_.received == len(head) + len(normal)
    assert st_.rejected.get(REASON_NOT_NEWER, 0) == gate.counts[REASON_NOT_NEWER]
    # a gap-free tail of the normal stream got through, missing at most gap + 1 messages
    got = [seq for seq, _ in accepted[k:]]
    assert got, "the normal stream was never handled again"
    assert got == list(range(got[0], end))
    assert got[0] - start <= RESTART_GAP + 1


@settings(max_examples=30, deadline=None, derandomize=True)
@given(before=st.lists(st.integers(0, 60), max_size=10), bogus=st.integers(0, 2**64 - 1),
       start=st.integers(0, 60), n=st.integers(1, 5))
def test_sensing_and_planner_follow_a_normal_stream_again_after_a_huge_seq(before, bogus,
                                                                          start, n):
    """The real consumers through a bus: the sensing node (truth -> scan) and the
    planner node (realtime: odom -> cmd), their gates set to gap 20, answer a normal
    stream again within gap + 1 of its messages after a valid message with any seq."""
    from services.planner.shell import PlannerNode, Settings as PlannerSettings
    from services.sensing.core import SensingCore
    from services.sensing.shell import SensingNode
    from shared.scenario import SensorSpec
    from shared.sequence import SeqGate
    from shared.topics import CLOCK, CMD, ODOM, SCAN, TARGET, TRUTH

    hub = MemoryHub()
    SensingNode(hub.bus(name="sensing"),
                SensingCore(SensorSpec(beams=8), seed=0, gate=SeqGate(gap=RESTART_GAP)))
    planner = PlannerNode(hub.bus(name="planner"), PlannerSettings())
    planner.odom_gate = SeqGate(gap=RESTART_GAP, unsequenced="accept")
    world, out = hub.bus(name="world"), {"scan": [], "cmd": []}
    world.subscribe(SCAN, lambda s: out["scan"].append(s.seq), depth=10_000)
    world.subscribe(CMD, lambda c: out["cmd"].append(c.seq), depth=10_000)
    world.publish(CLOCK, m.Clock(stamp=0.0, seq=0, dt=0.1, mode="realtime"))
    world.publish(TARGET, m.Target(stamp=0.0, x=80.0, y=80.0, tolerance=1.0))
    truth = codec.decode(TOPICS["truth"], pack(SAMPLES["truth"]))

    def send(seq: int, stamp: float) -> None:
        world.publish(TRUTH, truth.model_copy(update={"seq": seq, "stamp": stamp}))
        world.publish(ODOM, m.Odometry(stamp=stamp, seq=seq, x=20.0, y=20.0, radius=1.0,
                                       max_speed=5.0, dt=0.1))
        for _ in range(3):
            if not sum(b.drain() for b in hub._buses):
                break

    for i, s in enumerate([*before, bogus]):
        send(s, 0.1 * i)
    k = {name: len(v) for name, v in out.items()}
    end = start + RESTART_GAP + 1 + n
    for s in range(start, end):
        send(s, 100.0 + 0.1 * s)
    for name in ("scan", "cmd"):
        got = out[name][k[name]:]      # a repeated step is answered again: same seq
        assert got, f"no {name} for the normal stream"
        assert sorted(set(got)) == list(range(got[0], end)), (name, got)
        assert got[0] - start <= RESTART_GAP + 1, (name, got)
