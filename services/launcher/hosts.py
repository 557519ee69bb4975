"""The distributed profile (deploy/distributed/hosts.yaml): which host runs the router and
which processes of the graph, and the router endpoint every client connects to.

    goanav up --hosts deploy/distributed/hosts.yaml --host robot --scenario S [--lockstep]

starts, on the machine called ``robot`` in the file, only that host's processes (and the
router if it is that host's), all connecting to the router's endpoint
``tcp/<address of the router's host>:<port>`` with ``connect_timeout_ms`` and retry, so the
hosts may start in any order. The router's address is a setting: the router host's
``address`` in the file, replaced by ``router.endpoint`` in the file, replaced by
``--router`` on the command line. Nothing here is loopback-only: the addresses are the
ones the file names (the default profile, deploy/graph.yaml alone, stays on 127.0.0.1).
"""
from __future__ import annotations

import ipaddress
from pathlib import Path
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from shared.zconfig import ZenohSettings

from .graph import Graph, GraphError, load_graph

DEFAULT_HOSTS = Path(__file__).resolve().parents[2] / "deploy" / "distributed" / "hosts.yaml"


class HostSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    address: str = Field(..., description="the host's address on the network the hosts share "
                         "(IPv4 / IPv6 literal or a DNS name)")
    services: list[str] = Field(default_factory=list,
                                description="names of the graph's processes that run here")

    @field_validator("address")
    @classmethod
    def _address(cls, v: str) -> str:
        v = v.strip()
        if not v or any(c in v for c in "/ \t"):
            raise ValueError(f"address {v!r}: expected an IP address or a host name")
        return v


class RouterHostSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    host: str = Field(..., description="the host that runs the Zenoh router")
    port: int = Field(7447, ge=1, le=65535, description="TCP port the router listens on")
    endpoint: str | None = Field(None, description="explicit router endpoint (listen and "
                                 "connect), e.g. tcp/10.0.0.1:7447; default "
                                 "tcp/<address of host>:<port>")

    @field_validator("endpoint")
    @classmethod
    def _endpoint(cls, v: str | None) -> str | None:
        if v is not None:
            ZenohSettings(connect=[v])  # same endpoint check as every zenoh setting
        return v


class HostsProfile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    graph: str = Field("../graph.yaml", description="process graph, relative to this file")
    router: RouterHostSpec
    connect_timeout_ms: int = Field(60_000, ge=-1, description="how long each client waits "
                                    "for the router (then retries are given up), ms; -1 forever")
    hosts: dict[str, HostSpec]

    @model_validator(mode="after")
    def _hosts(self) -> "HostsProfile":
        if self.router.host not in self.hosts:
            raise ValueError(f"router.host {self.router.host!r} is not one of the hosts "
                             f"({', '.join(self.hosts)})")
        seen: dict[str, str] = {}
        for name, h in self.hosts.items():
            for p in h.services:
                if p in seen:
                    raise ValueError(f"process {p!r} is on two hosts: {seen[p]} and {name}")
                seen[p] = name
        return self

    def router_endpoint(self) -> str:
        if self.router.endpoint:
            return self.router.endpoint
        addr = self.hosts[self.router.host].address
        try:
            if ipaddress.ip_address(addr).version == 6:
                addr = f"[{addr}]"
        except ValueError:
            pass  # a host name
        return f"tcp/{addr}:{self.router.port}"

    def host_of(self, process: str) -> str | None:
        return next((n for n, h in self.hosts.items() if process in h.services), None)


class HostSelection(BaseModel):
    """What one host runs: the graph, the router (or not), its processes, the endpoint."""

    graph: Graph
    host: str
    router: str
    run_router: bool
    processes: list[str]
    connect_timeout_ms: int


def load_hosts(path: str | Path = DEFAULT_HOSTS) -> tuple[HostsProfile, Graph]:
    """The profile and its graph; every enabled process of the graph must be on a host."""
    path = Path(path)
    try:
        prof = HostsProfile.model_validate(yaml.safe_load(path.read_text()) or {})
    except (OSError, yaml.YAMLError) as exc:
        raise GraphError(f"{path}: {exc}") from None
    except ValidationError as exc:
        e = exc.errors()[0]
        loc = ".".join(map(str, e["loc"]))
        raise GraphError(f"{path}: {loc + ': ' if loc else ''}{e['msg']}") from None
    graph_path = Path(prof.graph)
    if not graph_path.is_absolute():
        graph_path = path.parent / graph_path
    graph = load_graph(graph_path)
    names = {p.name for p in graph.processes}
    unknown = sorted({s for h in prof.hosts.values() for s in h.services} - names)
    if unknown:
        raise GraphError(f"{path}: hosts name processes not in {graph_path}: {unknown} "
                         f"(the graph has {', '.join(sorted(names))})")
    homeless = [p.name for p in graph.processes if p.enabled and prof.host_of(p.name) is None]
    if homeless:
        raise GraphError(f"{path}: processes {homeless} of the graph are on no host")
    return prof, graph


def select_host(path: str | Path, host: str, router: str | None = None) -> HostSelection:
    """The part of the profile at ``path`` that runs on ``host`` (``router`` overrides the
    profile's router endpoint)."""
    prof, graph = load_hosts(path)
    if host not in prof.hosts:
        raise GraphError(f"{path}: no host {host!r} (hosts: {', '.join(prof.hosts)})")
    enabled = {p.name for p in graph.processes if p.enabled}
    return HostSelection(graph=graph, host=host, router=router or prof.router_endpoint(),
                         run_router=prof.router.host == host,
                         processes=[p for p in prof.hosts[host].services if p in enabled],
                         connect_timeout_ms=prof.connect_timeout_ms)
