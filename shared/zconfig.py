"""Zenoh configuration, built in one place.

Every config goanav builds has multicast scouting and gossip off and explicit endpoints.
The defaults are loopback only: clients connect to the router at ``tcp/127.0.0.1:7447``.
To run a service on another machine, point ``connect`` at the router's address (settings
file, ``--router`` flag, or ``GOANAV_ZENOH__CONNECT='["tcp/HOST:7447"]'``).

Secure profile (``profile: secure``, see deploy/secure/README.md): TLS endpoints (default
``tls/127.0.0.1:7448``), mutual TLS with certificates of a goanav test CA (the certificate
common name is the identity), user/password authentication, and on the router Zenoh
access control built from the policy file ``deploy/secure/acl.yaml`` (who may put on which
topic; key expressions come from :mod:`shared.topics`). A client sets ``identity``:

    GOANAV_ZENOH__PROFILE=secure GOANAV_ZENOH__IDENTITY=planner goanav run planner
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
SECURE_ROUTER = "tls/127.0.0.1:7448"
_ROOT = Path(__file__).resolve().parents[1]
SECURE_DIR = _ROOT / "deploy" / "secure" / "certs"      # written by `make certs`
SECURE_POLICY = _ROOT / "deploy" / "secure" / "acl.yaml"

# Zenoh 1.10 access-control message kinds other than publications.
_ACL_DECLARE = ["declare_subscriber", "declare_queryable", "query", "reply", "liveliness_token",
                "liveliness_query", "declare_liveliness_subscriber"]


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
    profile: Literal["plain", "secure"] = Field(
        "plain", description="plain: tcp, no authentication; secure: mutual TLS + user/password "
        "(+ access control on the router), see deploy/secure/README.md")
    identity: str | None = Field(None, description="secure profile, client: certificate common "
                                 "name and user name (world, sensing, tracking, planner, ...)")
    secure_dir: str | None = Field(None, description="secure profile: folder of ca.crt, "
                                   "<identity>.crt/.key/.password, router.crt/.key, users.txt "
                                   "(default deploy/secure/certs, made by `make certs`)")
    acl_file: str | None = Field(None, description="secure profile, router: access-control "
                                 "policy (YAML; default deploy/secure/acl.yaml)")

    @field_validator("connect", "listen")
    @classmethod
    def _explicit(cls, v: list[str]) -> list[str]:
        for ep in v:
            proto, _, rest = ep.partition("/")
            if proto not in ("tcp", "tls", "udp", "quic", "unixsock-stream") or not rest:
                raise ValueError(f"endpoint {ep!r} must look like tcp/HOST:PORT")
        return v

    @model_validator(mode="after")
    def _secure(self) -> "ZenohSettings":
        if self.profile != "secure":
            return self
        # the plain default endpoint becomes the secure one; every endpoint must be TLS
        if self.connect == [DEFAULT_ROUTER]:
            self.connect = [] if self.mode == "router" else [SECURE_ROUTER]
        if self.listen == [DEFAULT_ROUTER] or (self.mode == "router" and not self.listen):
            self.listen = [SECURE_ROUTER]
        bad = [ep for ep in self.connect + self.listen if not ep.startswith("tls/")]
        if bad:
            raise ValueError(f"secure profile: endpoints must be tls/HOST:PORT, not {bad}")
        if self.mode != "router" and not self.identity:
            raise ValueError("secure profile: a client needs zenoh.identity (its certificate "
                             "common name, e.g. planner)")
        if self.identity is not None and (not self.identity or ":" in self.identity
                                          or "/" in self.identity):
            raise ValueError(f"identity {self.identity!r}: no ':' or '/'")
        return self

    def secure_path(self) -> Path:
        return Path(self.secure_dir) if self.secure_dir else SECURE_DIR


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
    if s.profile == "secure":
        for key, value in secure_dict(s).items():
            d[key] = {**d.get(key, {}), **value}
    return d


# ------------------------------------------------------------------ secure profile
def secure_dict(s: ZenohSettings) -> dict[str, Any]:
    """TLS, authentication and (router) access-control sections of the secure profile.
    Reads the client's password file and the router's policy file."""
    folder = s.secure_path()
    ca = folder / "ca.crt"
    if not ca.is_file():
        raise FileNotFoundError(f"secure profile: {ca} not found (run `make certs`, or set "
                                f"zenoh.secure_dir)")
    tls: dict[str, Any] = {"root_ca_certificate": str(ca), "enable_mtls": True}
    out: dict[str, Any] = {}
    if s.mode == "router":
        tls.update(listen_certificate=str(folder / "router.crt"),
                   listen_private_key=str(folder / "router.key"))
        auth = {"usrpwd": {"dictionary_file": str(folder / "users.txt")}}
        out["access_control"] = acl_config(load_policy(s.acl_file or SECURE_POLICY))
    else:
        ident = s.identity or ""
        tls.update(connect_certificate=str(folder / f"{ident}.crt"),
                   connect_private_key=str(folder / f"{ident}.key"),
                   verify_name_on_connect=True)
        pw_file = folder / f"{ident}.password"
        try:
            password = pw_file.read_text().strip()
        except OSError as exc:
            raise FileNotFoundError(f"secure profile: no password for identity {ident!r}: "
                                    f"{exc}") from None
        auth = {"usrpwd": {"user": ident, "password": password}}
    out["transport"] = {"link": {"tls": tls}, "auth": auth}
    return out


def load_policy(path: str | Path) -> dict[str, Any]:
    """The access-control policy file: ``identities`` (list) and ``writers`` (topic name ->
    identities allowed to put on it)."""
    import yaml

    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{p}: cannot read the access-control policy: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("identities"), list) \
            or not isinstance(data.get("writers", {}), dict):
        raise ValueError(f"{p}: expected 'identities: [..]' and 'writers: {{topic: [..]}}'")
    return data


def acl_config(policy: dict[str, Any]) -> dict[str, Any]:
    """Zenoh ``access_control`` for a policy (default deny). Every listed identity may
    subscribe, query, reply, use liveliness on goanav keys, receive every publication and
    put on the topics nobody owns; only the writers of an owned topic may put on it (for
    every robot). Identities are matched by certificate common name AND user name."""
    from .topics import EVERYTHING, TOPICS

    identities = [str(i) for i in policy["identities"]]
    writers = {str(k): [str(w) for w in v] for k, v in (policy.get("writers") or {}).items()}
    unknown = [t for t in writers if t not in TOPICS]
    if unknown:
        raise ValueError(f"policy writers: unknown topics {unknown} (known: {', '.join(TOPICS)})")
    strangers = sorted({w for ws in writers.values() for w in ws} - set(identities))
    if strangers:
        raise ValueError(f"policy writers {strangers} are not in identities")
    open_keys = sorted({TOPICS[t].wildcard() for t in TOPICS if t not in writers})
    rules: list[dict[str, Any]] = [
        {"id": "declare", "messages": _ACL_DECLARE, "flows": ["ingress", "egress"],
         "permission": "allow", "key_exprs": [EVERYTHING]},
        {"id": "deliver", "messages": ["put"], "flows": ["egress"], "permission": "allow",
         "key_exprs": [EVERYTHING]},
        {"id": "put-open", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
         "key_exprs": open_keys},
    ]
    subjects: list[dict[str, Any]] = [
        {"id": "known", "cert_common_names": identities, "usernames": identities}]
    policies: list[dict[str, Any]] = [
        {"id": "everyone", "rules": ["declare", "deliver", "put-open"], "subjects": ["known"]}]
    for name in sorted({w for ws in writers.values() for w in ws}):
        subjects.append({"id": f"id-{name}", "cert_common_names": [name], "usernames": [name]})
    for topic, ws in sorted(writers.items()):
        if not ws:
            continue
        rules.append({"id": f"put-{topic}", "messages": ["put"], "flows": ["ingress"],
                      "permission": "allow", "key_exprs": [TOPICS[topic].wildcard()]})
        policies.append({"id": f"writers-{topic}", "rules": [f"put-{topic}"],
                         "subjects": [f"id-{w}" for w in ws]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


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
