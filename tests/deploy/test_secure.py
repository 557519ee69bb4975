"""The secure profile: mutual TLS + user/password + access control on the router.

Certificates are made with openssl in a temporary folder (the whole module is skipped,
with a message, when openssl is missing). The router is a session in this process on a
free loopback TLS port; every session is closed.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from services.cli import main
from shared import codec, messages as m
from shared.bus import ZenohBus
from shared.topics import CMD, EVENTS, SCAN, TOPICS, TRUTH
from shared.zconfig import (SECURE_POLICY, SECURE_ROUTER, ZenohSettings, acl_config,
                            build_config, config_dict, load_policy)

from tests.conftest import free_port
from tests.test_contract import sample_messages

from .conftest import load_secure, run_service, wait_for

pytestmark = pytest.mark.zenoh

CONNECT_TIMEOUT_MS = 600


def client(secure_dir: Path, ep: str, identity: str, **kw) -> ZenohSettings:
    return ZenohSettings(profile="secure", identity=identity, secure_dir=str(secure_dir),
                         connect=[ep], connect_timeout_ms=kw.pop("timeout_ms", 5000), **kw)


@pytest.fixture(scope="module")
def secure_router(secure_dir):
    """(endpoint, router session) of a secure router on a free loopback port."""
    import zenoh

    ep = f"tls/127.0.0.1:{free_port()}"
    s = ZenohSettings(mode="router", profile="secure", secure_dir=str(secure_dir), listen=[ep])
    session = zenoh.open(build_config(s))
    try:
        yield ep, session
    finally:
        session.close()


@pytest.fixture
def buses(secure_dir, secure_router):
    """Factory of secure ZenohBus clients (identity -> bus); all closed at the end."""
    ep, _ = secure_router
    made: list[ZenohBus] = []

    def make(identity: str, name: str | None = None) -> ZenohBus:
        b = ZenohBus(build_config(client(secure_dir, ep, identity)), name=name or identity)
        made.append(b)
        return b

    try:
        yield make
    finally:
        for b in made:
            b.close()


# ------------------------------------------------------------------ settings and policy
def test_secure_settings_need_tls_and_an_identity(tmp_path):
    s = ZenohSettings(profile="secure", identity="planner")
    assert s.connect == [SECURE_ROUTER] and SECURE_ROUTER.startswith("tls/127.0.0.1:")
    assert ZenohSettings(profile="secure", mode="router").listen == [SECURE_ROUTER]
    with pytest.raises(ValueError, match="identity"):
        ZenohSettings(profile="secure")
    with pytest.raises(ValueError, match="tls"):
        ZenohSettings(profile="secure", identity="planner", connect=["tcp/127.0.0.1:7000"])
    with pytest.raises(FileNotFoundError, match="make certs"):
        config_dict(ZenohSettings(profile="secure", identity="planner", secure_dir=str(tmp_path)))
    assert "transport" not in config_dict(ZenohSettings()) or \
        "auth" not in config_dict(ZenohSettings())["transport"]  # plain stays plain


def test_access_control_comes_from_the_policy_and_the_registry():
    acl = acl_config(load_policy(SECURE_POLICY))
    assert acl["enabled"] and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    policies = {p["id"]: p for p in acl["policies"]}
    subjects = {s["id"]: s for s in acl["subjects"]}
    assert rules["put-cmd"]["key_exprs"] == [CMD.wildcard()]
    assert rules["put-truth"]["key_exprs"] == [TRUTH.wildcard()]
    assert policies["writers-cmd"]["subjects"] == ["id-planner"]
    assert sorted(policies["writers-scan"]["subjects"]) == ["id-ext-sensor", "id-sensing"]
    assert subjects["id-planner"] == {"id": "id-planner", "cert_common_names": ["planner"],
                                      "usernames": ["planner"]}
    owned = {CMD.wildcard(), SCAN.wildcard(), TRUTH.wildcard()}
    assert set(rules["put-open"]["key_exprs"]) == {t.wildcard() for t in TOPICS.values()} - owned
    with pytest.raises(ValueError, match="unknown topics"):
        acl_config({"identities": ["a"], "writers": {"nope": ["a"]}})
    with pytest.raises(ValueError, match="not in identities"):
        acl_config({"identities": ["a"], "writers": {"cmd": ["b"]}})


def test_make_certs_writes_every_identity_with_san_and_keeps_existing_files(secure_dir, tmp_path):
    policy = load_policy(SECURE_POLICY)
    users = dict(line.split(":", 1) for line in (secure_dir / "users.txt").read_text().split())
    assert sorted(users) == sorted(policy["identities"])
    for name in [*policy["identities"], "router"]:
        text = subprocess.run(["openssl", "x509", "-in", str(secure_dir / f"{name}.crt"),
                               "-noout", "-subject", "-ext", "subjectAltName"],
                              capture_output=True, text=True, check=True).stdout
        assert f"CN = {name}" in text or f"CN={name}" in text
        assert "IP Address:127.0.0.1" in text and "DNS:localhost" in text
        assert (secure_dir / f"{name}.key").stat().st_mode & 0o077 == 0
    for name in policy["identities"]:
        assert users[name] == (secure_dir / f"{name}.password").read_text().strip()
        cfg = json.loads((secure_dir / f"client-{name}.json5").read_text())
        assert cfg["transport"]["auth"]["usrpwd"]["user"] == name
    router_cfg = json.loads((secure_dir / "router.json5").read_text())
    assert router_cfg["access_control"] == acl_config(policy)

    copy = tmp_path / "certs"
    shutil.copytree(secure_dir, copy)
    before = (copy / "planner.crt").read_bytes(), (copy / "planner.password").read_text()
    load_secure().make_certs(copy, identities=["lidar-2"], days=2)
    assert ((copy / "planner.crt").read_bytes(), (copy / "planner.password").read_text()) == before
    assert (copy / "lidar-2.crt").is_file() and "lidar-2:" in (copy / "users.txt").read_text()


# ------------------------------------------------------------------ authentication
def _open_with(cfg_dict: dict) -> float:
    """Try to open a session with this config; return the seconds it took to fail."""
    import zenoh

    t0 = time.monotonic()
    try:
        session = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg_dict)))
    except Exception:
        return time.monotonic() - t0
    session.close()
    raise AssertionError("the session opened")


def test_clients_without_valid_credentials_cannot_connect(secure_dir, secure_router, tmp_path):
    import zenoh

    ep, _ = secure_router
    good = config_dict(client(secure_dir, ep, "planner", timeout_ms=CONNECT_TIMEOUT_MS))
    tls, auth = good["transport"]["link"]["tls"], good["transport"]["auth"]

    def variant(tls_keep=None, pw=None, extra_tls=None) -> dict:
        d = json.loads(json.dumps(good))
        d["transport"]["link"]["tls"] = {k: v for k, v in tls.items()
                                         if tls_keep is None or k in tls_keep} | (extra_tls or {})
        d["transport"]["auth"] = {"usrpwd": {"user": "planner", "password": pw}} if pw else {}
        return d

    other_ca = tmp_path / "other"
    load_secure().make_certs(other_ca, days=2)
    cases = {
        "no certificate, no password": variant(["root_ca_certificate"]),
        "certificate, no password": variant(None, None),
        "certificate, wrong password": variant(None, "not-the-password"),
        "password, no certificate": variant(["root_ca_certificate"], auth["usrpwd"]["password"]),
        "another CA's certificate": variant(None, auth["usrpwd"]["password"], {
            "connect_certificate": str(other_ca / "planner.crt"),
            "connect_private_key": str(other_ca / "planner.key")}),
        "plain tcp to the TLS port": {**variant(["root_ca_certificate"]), "connect": {
            **good["connect"], "endpoints": [ep.replace("tls/", "tcp/")]}},
    }
    for what, cfg in cases.items():
        _open_with(cfg)  # raises AssertionError if it connects
    # the control: the same config with everything in place connects
    with zenoh.open(zenoh.Config.from_json5(json.dumps(good))) as session:
        assert str(session.zid())


# ------------------------------------------------------------------ access control
def _tagged(topic_name: str, tag: int):
    msg = sample_messages()[topic_name]
    return msg.model_copy(update={"seq": tag})


@pytest.mark.parametrize("topic_name,allowed,denied", [
    ("cmd", "planner", ["tracking", "intruder"]),
    ("scan", "ext-sensor", ["intruder", "planner"]),
    ("truth", "world", ["sensing", "intruder"]),
])
def test_only_the_policy_writers_reach_subscribers(topic_name, allowed, denied, buses,
                                                   secure_router):
    """Denied identities put first, then a marker on the open events topic on the same
    link and priority: once a marker arrives, their put would have arrived before it."""
    import zenoh

    _, router = secure_router
    topic = TOPICS[topic_name]
    key, marker_key = topic.key("r1"), EVENTS.key("r1")
    operator = buses("operator")
    got: list[int] = []
    markers: list[str] = []
    operator.subscribe(topic, lambda msg: got.append(msg.seq))
    operator.subscribe(EVENTS, lambda msg: markers.append(msg.source))
    local: list[int] = []   # a router-local observer too
    local_sub = router.declare_subscriber(
        key, lambda s: local.append(codec.decode(topic, s.payload.to_bytes()).seq))
    try:
        tags = {name: 1000 + i for i, name in enumerate([allowed, *denied])}
        for name in denied:
            session = buses(name).session
            pubs = [session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK,
                                              priority=zenoh.Priority.DATA)
                    for k in (key, marker_key)]
            assert wait_for(lambda: all(p.matching_status.matching for p in pubs))
            pubs[0].put(codec.encode(_tagged(topic_name, tags[name])))
            pubs[1].put(codec.encode(m.Event(stamp=0.0, kind="info", source=name)))
            assert wait_for(lambda: operator.drain() >= 0 and name in markers), name
        writer = buses(allowed)
        pub = writer.publisher(topic)
        assert wait_for(lambda: writer._zpubs[pub.key].matching_status.matching)
        pub.put(_tagged(topic_name, tags[allowed]))
        assert wait_for(lambda: operator.drain() >= 0 and tags[allowed] in got and
                        tags[allowed] in local)
        operator.spin(duration=0.3)
        assert got == [tags[allowed]] and local == [tags[allowed]]
        assert sorted(markers) == sorted(denied)
    finally:
        local_sub.undeclare()


def test_the_external_sensor_feeds_tracking_and_the_intruder_does_not(buses):
    """A foreign scan driver (raw session, hand-built msgpack) with the ext-sensor identity."""
    import msgpack

    tracking = buses("tracking")
    scans: list[m.LaserScan] = []
    tracking.subscribe(SCAN, scans.append)
    payload = dict(frame_id="ext-laser", stamp=1.0, seq=1, angle_min=-1.0, angle_max=1.0,
                   angle_increment=0.5, range_min=0.1, range_max=10.0,
                   ranges=[1.0, 2.0, 3.0, 4.0, 5.0], pose={"x": 0.0, "y": 0.0, "theta": 0.0})
    ext, intruder = buses("ext-sensor").session, buses("intruder").session
    ext_pub = ext.declare_publisher(SCAN.key("r1"))
    bad_pub = intruder.declare_publisher(SCAN.key("r1"))
    assert wait_for(lambda: ext_pub.matching_status.matching and bad_pub.matching_status.matching)
    for i in range(3):
        bad_pub.put(msgpack.packb({**payload, "frame_id": "intruder", "seq": 10 + i}))
        ext_pub.put(msgpack.packb({**payload, "seq": 20 + i}))
    assert wait_for(lambda: tracking.drain() >= 0 and len(scans) >= 3)
    tracking.spin(duration=0.3)
    assert [s.seq for s in scans] == [20, 21, 22]
    assert {s.frame_id for s in scans} == {"ext-laser"}
    ext_pub.undeclare()
    bad_pub.undeclare()


def test_health_liveliness_and_status_work_in_the_secure_profile(secure_dir, secure_router,
                                                                 capsys):
    ep, _ = secure_router
    t, stop, box = run_service(build_config(client(secure_dir, ep, "planner")), "planner")
    try:
        args = ["status", "--router", ep, "--json", "--set", "zenoh.profile=secure",
                "--set", "zenoh.identity=operator", "--set", f"zenoh.secure_dir={secure_dir}"]

        def listed():
            capsys.readouterr()
            if main(args) != 0:
                return False
            out = json.loads(capsys.readouterr().out)
            return [(r["service"], r["alive"], r["health"]["pid"]) for r in out["services"]] == [
                ("planner", True, os.getpid())]

        assert wait_for(listed, timeout_s=10, poll_s=0.2)
    finally:
        stop.set()
        t.join(10)
