"""Zenoh configuration, built in one place.

Every config goanav builds has multicast scouting and gossip off and explicit endpoints.
The defaults are loopback only: clients connect to the router at ``tcp/127.0.0.1:7447``.
To run a service on another machine, point ``connect`` at the router's address (settings
file, ``--router`` flag, or ``GOANAV_ZENOH__CONNECT='["tcp/HOST:7447"]'``).
"""
from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"


class ZenohSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    mode: Literal["client", "peer", "router"] = Field("client", description="zenoh session mode")
    connect: list[str] = Field(default_factory=lambda: [DEFAULT_ROUTER],
                               description="endpoints to connect to (the router)")
    listen: list[str] = Field(default_factory=list, description="endpoints to listen on")
    connect_timeout_ms: int = Field(10_000, ge=-1, description="how long open() waits for the router, ms (-1: forever)")
    retry_period_init_ms: int = Field(100, ge=1)
    retry_period_max_ms: int = Field(1000, ge=1)
    shared_memory: bool = Field(False, description="zenoh shared-memory transport (leaves files in /dev/shm)")
    lease_ms: int | None = Field(None, ge=100, description="transport lease, ms (liveliness loss of a hung peer)")
    config_file: str | None = Field(None, description="a zenoh JSON5 config file to start from (TLS, ACL, ...)")
    extra: dict[str, Any] = Field(default_factory=dict,
                                  description="dotted zenoh config path -> value, inserted last")

    @field_validator("connect", "listen")
    @classmethod
    def _explicit(cls, v: list[str]) -> list[str]:
        for ep in v:
            proto, _, rest = ep.partition("/")
            if proto not in ("tcp", "tls", "udp", "quic", "unixsock-stream") or not rest:
                raise ValueError(f"endpoint {ep!r} must look like tcp/HOST:PORT")
        return v


def config_dict(s: ZenohSettings) -> dict[str, Any]:
    """The JSON5-able dict for ``s`` (without the config_file base)."""
    d: dict[str, Any] = {
        "mode": s.mode,
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"shared_memory": {"enabled": s.shared_memory}},
    }
    if s.mode == "router":
        d["scouting"]["delay"] = 0
        d["listen"] = {"endpoints": s.listen or [DEFAULT_ROUTER]}
        if s.connect and s.connect != [DEFAULT_ROUTER]:
            d["connect"] = {"endpoints": s.connect}
    else:
        d["connect"] = {
            "endpoints": s.connect,
            "timeout_ms": s.connect_timeout_ms,
            "exit_on_failure": True,
            "retry": {"period_init_ms": s.retry_period_init_ms,
                      "period_max_ms": s.retry_period_max_ms,
                      "period_increase_factor": 2},
        }
        if s.listen:
            d["listen"] = {"endpoints": s.listen}
    return d


def build_config(s: ZenohSettings) -> Any:
    """A zenoh.Config for ``s``."""
    import zenoh

    cfg = zenoh.Config.from_file(s.config_file) if s.config_file else zenoh.Config()
    for key, value in config_dict(s).items():
        _insert(cfg, key, value)
    if s.lease_ms is not None:
        cfg.insert_json5("transport/link/tx/lease", json.dumps(s.lease_ms))
    for path, value in s.extra.items():
        cfg.insert_json5(path.replace(".", "/"), json.dumps(value))
    return cfg


def _insert(cfg: Any, path: str, value: Any) -> None:
    """Insert leaf by leaf, so that sibling defaults stay; where the config has no such
    leaf yet (a null section such as connect/retry), insert the whole section."""
    if isinstance(value, dict) and value:
        try:
            for k, v in value.items():
                _insert(cfg, f"{path}/{k}", v)
            return
        except Exception:
            pass
    cfg.insert_json5(path, json.dumps(value))


def router_settings(listen: str = DEFAULT_ROUTER) -> ZenohSettings:
    return ZenohSettings(mode="router", listen=[listen], connect=[])


def client_settings(router: str = DEFAULT_ROUTER, **kw: Any) -> ZenohSettings:
    return ZenohSettings(mode="client", connect=[router], **kw)
