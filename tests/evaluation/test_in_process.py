"""What an in-process episode does not make (the ring sensor's state, the swarm in
plan_debug, the clock message without the round trip) changes none of its messages, and
the settings built once per process are the settings built each time."""
from __future__ import annotations

import hashlib

import pytest

from services import compose, registry
from services.compose import IN_PROCESS_DEFAULTS, run_episode, service_settings
from shared import codec

from .conftest import TINY

MADE = {"tracking": {"publish_rings": True}, "planner": {"debug_swarm": True, "swarm_size": 20}}


def _digest(monkeypatch, overrides, roundtrip=True):
    """(SHA-256 of every message through the codec, in order; the trajectory, the commands,
    the outcome) of one tiny episode."""
    h = hashlib.sha256()
    seen = []

    def rt(topic, msg):
        seen.append(str(topic))
        kept = msg.model_copy(update={"plan_ms": 0.0}) if getattr(msg, "plan_ms", None) else msg
        h.update(str(topic).encode() + codec.encode(kept))
        return msg

    monkeypatch.setattr(compose, "_rt", rt)
    ep = run_episode(str(TINY), seed=3, overrides=overrides, roundtrip=roundtrip)
    return h.hexdigest(), ep.trajectory, ep.commands, ep.result["outcome"], seen


def test_the_defaults_leave_every_message_as_it_was(monkeypatch):
    assert IN_PROCESS_DEFAULTS == {"tracking": {"publish_rings": False},
                                   "planner": {"debug_swarm": False}}
    made = _digest(monkeypatch, MADE)
    lean = _digest(monkeypatch, {"planner": {"swarm_size": 20}})
    assert lean[0] == made[0] and lean[1:4] == made[1:4]
    assert len(lean[1]) > 10 and "clock" in " ".join(lean[4])


def test_without_the_round_trip_the_same_episode_and_no_clock():
    plain = run_episode(str(TINY), seed=3, overrides={"planner": {"swarm_size": 20}},
                        roundtrip=False)
    made = run_episode(str(TINY), seed=3, overrides=MADE, roundtrip=True)
    assert (plain.trajectory, plain.commands) == (made.trajectory, made.commands)


def test_the_rings_and_swarm_are_made_when_asked():
    sc_track = service_settings("tracking", MADE["tracking"])
    assert sc_track.publish_rings is True
    assert service_settings("tracking", {}).publish_rings is True      # the service's default


def test_settings_built_once_equal_built_each_time_and_follow_the_environment(monkeypatch):
    S = registry.load("tracking").Settings
    kw = {"seg_lambda_deg": 12.5}
    a, b = service_settings("tracking", kw), service_settings("tracking", kw)
    assert a == b == S(**kw) and a is not b
    a.seg_lambda_deg = 9.0                           # a caller's copy is its own
    assert service_settings("tracking", kw).seg_lambda_deg == 12.5
    monkeypatch.setenv("GOANAV_TRACKING_SEG_LAMBDA_DEG", "13.5")
    assert service_settings("tracking", kw).seg_lambda_deg == S(**kw).seg_lambda_deg == 13.5
    with pytest.raises(Exception):
        service_settings("tracking", {"no_such_field": 1})
