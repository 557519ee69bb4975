"""The process graph (deploy/graph.yaml): model, validation, and the command lines it means."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Collection

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from shared.topics import TOPICS
from shared.zconfig import DEFAULT_ROUTER

from .. import registry

DEFAULT_GRAPH = Path(__file__).resolve().parents[2] / "deploy" / "graph.yaml"


class GraphError(ValueError):
    pass


class RouterSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    listen: str = DEFAULT_ROUTER


class ProcessSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str
    service: str
    inputs: list[str] = Field(default_factory=list)
    outputs: list[str] = Field(default_factory=list)
    settings: dict[str, Any] = Field(default_factory=dict)
    enabled: bool = True

    @field_validator("service")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in registry.SERVICES:
            raise ValueError(f"unknown service {v!r} (known: {', '.join(registry.SERVICES)})")
        return v

    @field_validator("inputs", "outputs")
    @classmethod
    def _topics(cls, v: list[str]) -> list[str]:
        bad = [t for t in v if t not in TOPICS]
        if bad:
            raise ValueError(f"unknown topics {bad} (known: {', '.join(TOPICS)})")
        return v


class Graph(BaseModel):
    model_config = ConfigDict(extra="forbid")
    router: RouterSpec = Field(default_factory=RouterSpec)
    processes: list[ProcessSpec]

    def check(self) -> None:
        produced = {t for p in self.processes if p.enabled for t in p.outputs}
        for p in self.processes:
            if not p.enabled:
                continue
            missing = [t for t in p.inputs if t not in produced]
            if missing:
                raise GraphError(f"process {p.name!r} reads {missing} but no process writes it")
        names = [p.name for p in self.processes]
        if len(set(names)) != len(names):
            raise GraphError("process names must be unique")


def load_graph(path: str | Path = DEFAULT_GRAPH) -> Graph:
    path = Path(path)
    try:
        g = Graph.model_validate(yaml.safe_load(path.read_text()) or {})
    except (OSError, yaml.YAMLError) as exc:
        raise GraphError(f"{path}: {exc}") from None
    except ValidationError as exc:
        e = exc.errors()[0]
        raise GraphError(f"{path}: {'.'.join(map(str, e['loc']))}: {e['msg']}") from None
    try:
        g.check()
    except GraphError as exc:
        raise GraphError(f"{path}: {exc}") from None
    return g


def _yaml_value(v: Any) -> str:
    return yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()


def command_lines(graph: Graph, router: str, scenario: str | None, seed: int | None,
                  lockstep: bool, extra_settings: dict[str, dict[str, Any]] | None = None,
                  python: str = sys.executable,
                  only: Collection[str] | None = None, run: str = "",
                  pace: float | None = None,
                  enable: Collection[str] = ()) -> list[tuple[str, list[str]]]:
    """(name, argv) for every enabled process of ``graph`` (only those named in ``only``,
    when given: one host's share of a distributed profile). ``run``: the run id given to
    every service; ``pace``: the lockstep pace of the world. ``enable``: optional processes
    (``enabled: false`` in the graph) to start as well, e.g. view, record."""
    out = []
    for p in graph.processes:
        if not (p.enabled or p.name in enable) or (only is not None and p.name not in only):
            continue
        fields = registry.load(p.service).Settings.model_fields
        argv = [python, "-m", "services.cli", "run", p.service, "--router", router]
        if scenario and "scenario" in fields:
            argv += ["--scenario", str(scenario)]
        if seed is not None and "seed" in fields:
            argv += ["--seed", str(seed)]
        if lockstep and "clock_mode" in fields:
            argv += ["--lockstep"]
        settings = dict(p.settings)
        if run and "run" in fields:
            settings["run"] = run
        if pace is not None and lockstep and "pace" in fields:
            settings["pace"] = pace
        settings.update((extra_settings or {}).get(p.name, {}))
        for k, v in settings.items():
            argv += ["--set", f"{k}={_yaml_value(v)}"]
        out.append((p.name, argv))
    return out
