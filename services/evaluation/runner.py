"""Run episodes for the evaluation: in this process (the cores composed,
services.compose.run_episode, in parallel over processes) or through the real services
over Zenoh in lockstep (``goanav up --lockstep --headless --exit-on-done``, one router per
episode on a free loopback port). Both give the same episode line except the plan_ms
timings.

    jobs = make_jobs(["deploy/scenarios/static30.yaml"], ["goa"], runs=5, seed=1)
    rows = run_jobs(jobs, n_jobs=2)            # list of episode lines (dicts), job order

The sweep machinery (streaming, --resume, the process pool and Dask clusters) is in
:mod:`services.evaluation.sweep`.
"""
from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import traceback
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

from services.compose import RESULT_KEYS
from shared.scenario import Scenario, load_scenario
from shared.settings import SettingsError, merge_settings, parse_set

from .metrics import score
from .shortest import shortest_length

LINE_KEYS = RESULT_KEYS + ("scenario", "planner", "seed", "shortest_path", "ratio_shortest",
                           "ratio_straight", "unsafe_time", "smoothness", "score")
"""The first keys of every episodes.jsonl line (then every other metric of the world, then
``perception``, ``sets`` and ``transport``)."""

TIMING_KEYS = ("plan_ms_p50", "plan_ms_p99", "transport")
"""Keys that depend on the machine and the wall clock (planning time; the world service's
message counters), not on the seed."""

ZENOH_WALL_TIMEOUT_S = 900.0
SUSPECT_COUNTERS = ("stale_cmds", "future_cmds", "late_cmds", "overruns")
"""World service counters that, when non-zero in lockstep, may make a via-Zenoh episode
differ from the composed one (a command for an older/newer step arrived)."""


@dataclass
class Job:
    """One episode to run: scenario file, planner name, seed, --set overrides
    ("SERVICE:KEY=VALUE", SERVICE one of world, sensing, tracking, planner) and what the
    planner perceives ("tracked": the tracker's obstacles; "truth": the true ones,
    evaluation only)."""

    scenario_file: str
    planner: str
    seed: int
    sets: tuple[str, ...] = field(default_factory=tuple)
    perception: str = "tracked"


def parse_sets(sets: tuple[str, ...] | list[str]) -> dict[str, dict[str, Any]]:
    """["planner:swarm_size=20"] -> {"planner": {"swarm_size": 20}}; dotted keys merge
    deeply (``planner:options.a=1`` and ``planner:options.b=2`` give both, the later item
    winning on the same key), as ``goanav run --set``; SettingsError on bad items."""
    out: dict[str, dict[str, Any]] = {}
    for item in sets:
        name, sep, kv = item.partition(":")
        if not sep or not name or "=" not in kv:
            raise SettingsError(f"--set {item!r}: expected SERVICE:KEY=VALUE")
        out[name] = merge_settings(out.get(name, {}), parse_set([kv]))
    return out


def make_jobs(scenario_files: list[str], planners: list[str], runs: int, seed: int,
              sets: tuple[str, ...] = (), perception: str = "tracked") -> list[Job]:
    """Every scenario x planner x run; run i uses seed ``seed + i``."""
    return [Job(str(f), p, seed + i, tuple(sets), perception)
            for f in scenario_files for p in planners for i in range(runs)]


def job_key(job: Job) -> tuple:
    """What identifies an episode (the --resume key): scenario name, planner, seed, the
    --set items and the perception."""
    return (_scenario(job.scenario_file).name, job.planner, int(job.seed), tuple(job.sets),
            job.perception)


def line_key(line: dict[str, Any]) -> tuple:
    """:func:`job_key` of the job an episodes.jsonl line came from (lines without ``sets``
    or ``perception`` were tracked runs without --set)."""
    return (line.get("scenario"), line.get("planner"), int(line.get("seed", -1)),
            tuple(line.get("sets") or ()), line.get("perception") or "tracked")


@lru_cache(maxsize=64)
def _scenario(path: str) -> Scenario:
    return load_scenario(path)


SCENARIO_SET = "scenario"
"""``--set scenario:KEY=VALUE`` rewrites the scenario itself when it is loaded, e.g.
``--set scenario:robot.drive=unicycle`` runs any scenario with a differential-drive robot
(the other fields of the file kept; the scenario's name is unchanged, the item is in the
line's ``sets`` and its ``drive``)."""


def with_overrides(sc: Scenario, overrides: dict[str, Any] | None) -> Scenario:
    """``sc`` with the nested fields of ``overrides`` replaced (validated as a file would
    be); SettingsError naming the field when the result is not a valid scenario."""
    if not overrides:
        return sc
    from pydantic import ValidationError

    try:
        return Scenario.model_validate(merge_settings(sc.model_dump(), overrides))
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(x) for x in err["loc"])
        raise SettingsError(f"--set {SCENARIO_SET}:{where}: {err['msg']}") from None


def job_scenario(job: Job) -> Scenario:
    """The scenario ``job`` runs: its file with the job's ``scenario:`` --set items applied."""
    return with_overrides(_scenario(job.scenario_file), parse_sets(job.sets).get(SCENARIO_SET))


def _fin(x: Any) -> Any:
    return None if isinstance(x, float) and not math.isfinite(x) else x


def episode_line(sc: Scenario, result: dict[str, Any], planner: str, seed: int,
                 transport_keys: set[str] | None = None, sets: tuple[str, ...] = (),
                 perception: str = "tracked") -> dict[str, Any]:
    """The episodes.jsonl line: :data:`LINE_KEYS` first, then the world's other metrics,
    then ``drive`` (the robot's: holonomic or unicycle), ``perception`` ("tracked", or "truth": the planner was given the true obstacles,
    an evaluation-only mode) and ``sets`` (the --set items), last ``transport``: the world
    service's own counters (``transport_keys`` of ``result``; None in process).

    ``shortest_path``: the reference path among the static obstacles (None for a moving
    target); ``ratio_shortest`` / ``ratio_straight``: path_length over it / over the
    straight distance (None when undefined); ``score``: :func:`metrics.score` (None without
    a shortest path)."""
    from services.world.core import resolved_world

    L_ref = shortest_length(resolved_world(sc, seed))   # the episode's own world (resolved once)
    L = result.get("path_length")
    straight = result.get("straight_distance")
    line: dict[str, Any] = {k: result.get(k) for k in RESULT_KEYS}
    line.update(scenario=sc.name, planner=planner, seed=int(seed), shortest_path=L_ref,
                ratio_shortest=(L / L_ref if L is not None and L_ref else None),
                ratio_straight=(L / straight if L is not None and straight else None),
                unsafe_time=result.get("unsafe_time"), smoothness=result.get("smoothness"),
                score=score(result.get("outcome"), result.get("arrival_time"), L_ref, sc.units))
    for k, v in result.items():
        if k not in line and (transport_keys is None or k not in transport_keys):
            line[k] = v
    line["drive"] = sc.robot.drive
    line["perception"] = perception
    line["sets"] = list(sets)
    line["transport"] = (None if not transport_keys else
                         {k: result[k] for k in result if k in transport_keys})
    return {k: _fin(v) for k, v in line.items()}


def run_job(job: Job) -> dict[str, Any]:
    """One episode in this process (the composed cores). The messages stay the objects
    the cores built (no msgpack round trip nor re-validation: they never leave the
    process); the lines are the same as with the round trip (tests/evaluation)."""
    from services.compose import run_episode

    sc = job_scenario(job)
    ep = run_episode(sc, seed=job.seed, planner=job.planner, overrides=parse_sets(job.sets),
                     perception=job.perception, roundtrip=False)
    return episode_line(sc, ep.result, job.planner, job.seed, sets=job.sets,
                        perception=job.perception)


def run_job_keep(job: Job, keep_perception: bool = False):
    """(scenario, Episode with every WorldTruth kept, and with ``keep_perception`` every
    step's scan and obstacle list): for figures and GIFs."""
    from services.compose import run_episode

    sc = job_scenario(job)
    return sc, run_episode(sc, seed=job.seed, planner=job.planner,
                           overrides=parse_sets(job.sets), keep_truth=True,
                           perception=job.perception, roundtrip=False,
                           keep_perception=keep_perception)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def up_command(job: Job, port: int, wall_timeout_s: float = ZENOH_WALL_TIMEOUT_S) -> list[str]:
    """The ``goanav up`` command line that runs ``job`` through the services."""
    argv = [sys.executable, "-m", "services.cli", "up", "--scenario", job.scenario_file,
            "--seed", str(job.seed), "--lockstep", "--headless", "--exit-on-done", "--json",
            "--picture", "none", "--router", f"tcp/127.0.0.1:{port}",
            "--wall-timeout", f"{wall_timeout_s:g}", "--set", f"planner:planner={job.planner}"]
    for item in job.sets:                       # after ours: the user's --set wins
        argv += ["--set", item]
    return argv


def run_job_zenoh(job: Job, wall_timeout_s: float = ZENOH_WALL_TIMEOUT_S) -> dict[str, Any]:
    """One episode through the services over Zenoh (separate processes, lockstep)."""
    if job.perception != "tracked":
        raise ValueError("--via-zenoh runs the services, whose planner always gets the tracker's obstacles")
    if SCENARIO_SET in parse_sets(job.sets):
        raise ValueError(f"--set {SCENARIO_SET}:... runs in process only (the services load "
                         "the scenario file); drop --via-zenoh or write a scenario file")
    sc = _scenario(job.scenario_file)
    proc = subprocess.run(up_command(job, free_port(), wall_timeout_s), capture_output=True,
                          text=True, timeout=wall_timeout_s + 60,
                          cwd=os.getcwd(), env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        tail = "\n".join(proc.stderr.strip().splitlines()[-15:])
        raise RuntimeError(f"goanav up gave no episode line (exit {proc.returncode}):\n{tail}")
    res = json.loads(lines[-1])
    from services.world.core import WorldCore

    core_keys = set(WorldCore(sc, job.seed).metrics()) | {"outcome", "scenario", "planner", "seed"}
    line = episode_line(sc, res, job.planner, job.seed, set(res) - core_keys, sets=job.sets)
    odd = {k: v for k, v in (line["transport"] or {}).items()
           if k in SUSPECT_COUNTERS and v} | ({"deadlines_missed": line["deadlines_missed"]}
                                             if line.get("deadlines_missed") else {})
    if odd:
        print(f"goanav bench: {sc.name}:{job.planner}:{job.seed} via Zenoh: {odd}; the "
              "episode may differ from the in-process one", file=sys.stderr)
    return line


def error_line(job: Job, exc: BaseException) -> dict[str, Any]:
    """The line of an episode that could not run (outcome "error", kept, not lost)."""
    name = job.scenario_file
    try:
        name = _scenario(job.scenario_file).name
    except Exception:  # noqa: BLE001 - the original error matters
        pass
    line: dict[str, Any] = {k: None for k in LINE_KEYS}
    line.update(outcome="error", scenario=name, planner=job.planner, seed=job.seed,
                perception=job.perception, sets=list(job.sets),
                error=f"{type(exc).__name__}: {exc}")
    return line


def _user_errors() -> tuple[type[Exception], ...]:
    from services.planner.base import OptionsError
    from shared.scenario import ScenarioError
    return ScenarioError, SettingsError, OptionsError


def _safe(fn: Callable[[Job], dict], job: Job) -> dict:
    _USER_ERRORS = _user_errors()
    try:
        return fn(job)
    except _USER_ERRORS as exc:   # a bad scenario, setting or option: one line, no trace
        print(f"goanav bench: {Path(job.scenario_file).name} {job.planner} seed {job.seed}: "
              f"{exc}", file=sys.stderr)
        return error_line(job, exc)
    except Exception as exc:  # noqa: BLE001 - one bad episode must not lose the others
        traceback.print_exc(file=sys.stderr)   # a fault of the code: the whole trace
        return error_line(job, exc)


def _safe_local(job: Job) -> dict:
    return _safe(run_job, job)


def _safe_zenoh(job: Job) -> dict:
    return _safe(run_job_zenoh, job)


def run_jobs(jobs: list[Job], n_jobs: int | None = None, via_zenoh: bool = False,
             progress: bool = True, cluster: str | None = None) -> list[dict[str, Any]]:
    """Run every job; the lines come back in job order. ``n_jobs``: worker processes
    (default: all cores); with ``via_zenoh`` each worker runs one ``goanav up`` at a time;
    ``cluster``: a Dask scheduler address instead of the local pool
    (:func:`services.evaluation.sweep.stream`)."""
    from .sweep import stream

    out: list[dict | None] = [None] * len(jobs)
    for i, line in stream(jobs, n_jobs, via_zenoh=via_zenoh, cluster=cluster, progress=progress):
        out[i] = line
    return [r for r in out if r is not None]


def strip_timings(line: dict[str, Any]) -> dict[str, Any]:
    """The line without its wall-clock timings (what must match across runs and modes)."""
    return {k: v for k, v in line.items() if k not in TIMING_KEYS}


def find_scenario(name: str, files: list[str]) -> str | None:
    """The file among ``files`` whose scenario name (or file stem) is ``name``; else
    deploy/scenarios/NAME.yaml when it exists."""
    for f in files:
        try:
            if _scenario(str(f)).name == name or Path(f).stem == name:
                return str(f)
        except Exception:  # noqa: BLE001 - reported when the file is used
            if Path(f).stem == name:
                return str(f)
    default = Path(__file__).resolve().parents[2] / "deploy" / "scenarios" / f"{name}.yaml"
    return str(default) if default.exists() else None
