"""``goanav bench``: every scenario x planner x seeded run, the episode lines, the summary,
the report beside the paper's numbers, and the figures."""
from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path

PROG = "goanav bench"
TRUTH_NOTE = ("Perception: TRUTH. The planner was given the true obstacles (exact shapes and "
              "velocities, evaluation only, never a service default), not the tracker's: "
              "failures here are the planner's own.")


class UsageError(ValueError):
    """A bad argument: printed as 'goanav bench: ...', exit code 2."""


def known_planners() -> list[str]:
    from services.planner.base import PLANNERS, load_plugins

    load_plugins()
    return sorted(PLANNERS)


def _planners(names: list[str]) -> list[str]:
    known = known_planners()
    out: list[str] = []
    for n in names:
        for x in (known if n == "all" else [n]):
            if x not in known:
                raise UsageError(f"unknown planner {x!r}; known: {', '.join(known)} (or 'all')")
            if x not in out:
                out.append(x)
    return out


def _scenarios(files: list[str]) -> list[str]:
    from shared.scenario import ScenarioError

    from .runner import _scenario

    names: dict[str, str] = {}
    for f in files:
        if not Path(f).is_file():
            raise UsageError(f"--scenario {f}: no such file")
        try:
            sc = _scenario(str(f))
        except (ScenarioError, ValueError) as exc:
            raise UsageError(f"--scenario {f}: {exc}") from None
        if sc.name in names:
            raise UsageError(f"--scenario {f}: scenario name {sc.name!r} also in {names[sc.name]}")
        names[sc.name] = str(f)
    return list(names.values())


def _parse_only(text: str) -> tuple[str, str, int]:
    parts = text.rsplit(":", 2)
    if len(parts) != 3:
        raise UsageError(f"--only {text!r}: expected SCENARIO:PLANNER:SEED")
    try:
        return parts[0], parts[1], int(parts[2])
    except ValueError:
        raise UsageError(f"--only {text!r}: SEED must be an integer") from None


def _check_scenario_sets(files: list[str], sets: tuple[str, ...], via_zenoh: bool) -> None:
    """The ``--set scenario:...`` items (and --drive) give a valid scenario for every file
    (SettingsError naming the field otherwise) and are not combined with --via-zenoh."""
    from .runner import SCENARIO_SET, _scenario, parse_sets, with_overrides

    ov = parse_sets(sets).get(SCENARIO_SET)
    if not ov:
        return
    if via_zenoh:
        raise UsageError(f"--set {SCENARIO_SET}:... / --drive run in process only; drop --via-zenoh")
    for f in files:
        with_overrides(_scenario(f), ov)


def _only(args: argparse.Namespace, sets: tuple[str, ...]) -> int:
    from .runner import Job, episode_line, find_scenario, run_job, run_job_keep, run_job_zenoh

    scen, planner, seed = _parse_only(args.only)
    _planners([planner])
    f = find_scenario(scen, args.scenario or [])
    if f is None:
        raise UsageError(f"--only: no scenario named {scen!r} among --scenario files nor in "
                         "deploy/scenarios/")
    _scenarios([f])
    _check_scenario_sets([f], sets, args.via_zenoh)
    job = Job(f, planner, seed, sets, args.perception)
    if args.gif is not None:
        from .bench_figures import figures_module

        figs, msg = figures_module()
        if figs is None:
            raise UsageError(f"--gif: {msg}")
        sc, ep = run_job_keep(job, keep_perception=args.gif_knowledge)
        line = episode_line(sc, ep.result, planner, seed, sets=sets, perception=args.perception)
        gif = Path(args.gif or Path(args.out or "out/bench") / f"{sc.name}-{planner}-seed{seed}.gif")
        gif.parent.mkdir(parents=True, exist_ok=True)
        figs.episode_gif(sc, ep, gif, knowledge=args.gif_knowledge)
        print(f"{PROG}: wrote {gif}", file=sys.stderr)
    else:
        line = run_job_zenoh(job) if args.via_zenoh else run_job(job)
    print(json.dumps(line), flush=True)
    return 0


def bench(args: argparse.Namespace) -> int:
    """The ``goanav bench`` command."""
    from shared.settings import SettingsError

    from .metrics import summarise
    from .report import report_markdown, write_summary_csv
    from .runner import SCENARIO_SET, make_jobs, parse_sets
    from .sweep import run_sweep

    try:
        sets = tuple(args.set) + ((f"{SCENARIO_SET}:robot.drive={args.drive}",)
                                  if args.drive else ())
        parse_sets(sets)
        if args.gif_knowledge and args.gif is None:
            raise UsageError("--gif-knowledge draws the GIF's second panel; give --gif too")
        if args.jobs is not None and args.jobs < 1:
            raise UsageError(f"--jobs {args.jobs}: must be at least 1")
        if args.perception == "truth" and args.via_zenoh:
            raise UsageError("--perception truth runs in process only (the services' planner "
                             "always gets the tracker's obstacles); drop --via-zenoh")
        if args.cluster and args.via_zenoh:
            raise UsageError("--cluster runs the composed cores; it cannot be combined with --via-zenoh")
        if args.only:
            return _only(args, sets)
        if args.gif is not None:
            raise UsageError("--gif needs --only SCENARIO:PLANNER:SEED")
        if not args.scenario:
            raise UsageError("--scenario: give at least one scenario file")
        if args.runs < 1:
            raise UsageError(f"--runs {args.runs}: must be at least 1")
        if not args.out:
            raise UsageError("--out DIR is required (except with --only)")
        files = _scenarios(args.scenario)
        _check_scenario_sets(files, sets, args.via_zenoh)
        planners = _planners(args.planner or ["goa"])
    except (UsageError, SettingsError) as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = make_jobs(files, planners, args.runs, args.seed, sets, args.perception)
    n_jobs = args.jobs or (1 if args.via_zenoh else os.cpu_count() or 1)
    where = (f"on the Dask cluster at {args.cluster}" if args.cluster else
             "through the services over Zenoh" if args.via_zenoh else f"in process, {n_jobs} job(s)")
    print(f"{PROG}: {len(files)} scenario(s) x {len(planners)} planner(s) x {args.runs} run(s) "
          f"= {len(jobs)} episodes, {where}, perception {args.perception}"
          + (" (evaluation only: the planner gets the true obstacles)"
             if args.perception == "truth" else ""), file=sys.stderr)
    from .bench_figures import SweepFigures, figure_group, figures_missing
    from .runner import _scenario
    from .sweep import SideTasks

    msg = "figures not written (--no-figures)" if args.no_figures else figures_missing()
    side = SideTasks()
    figs = None if msg else SweepFigures({_scenario(f).name: f for f in files}, planners, sets,
                                         out, args.perception, side)
    try:   # each scenario's figures drawn as soon as its episodes are in (bench_figures.py)
        rows = run_sweep(jobs, out / "episodes.jsonl", n_jobs, via_zenoh=args.via_zenoh,
                         cluster=args.cluster, resume=args.resume, progress=not args.no_progress,
                         group=figure_group, on_group=figs.on_group if figs else None,
                         side=side)
    except (OSError, RuntimeError, TimeoutError) as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        from .sweep import read_done

        print(f"\n{PROG}: stopped; {len(read_done(out / 'episodes.jsonl'))} finished episode(s) "
              f"kept in {out / 'episodes.jsonl'} (--resume runs the rest)", file=sys.stderr)
        return 130
    write_summary_csv(summarise(rows), out / "summary.csv")
    figures = figs.made() if figs else {}
    if msg:
        print(f"{PROG}: {msg}", file=sys.stderr)
    command = _command(files, planners, args, sets)
    note = "\n\n".join(x for x in (TRUTH_NOTE if args.perception == "truth" else None, msg) if x)
    (out / "report.md").write_text(report_markdown(rows, figures, command, note or None))
    n_err = sum(r.get("outcome") == "error" for r in rows)
    print(f"{PROG}: wrote {out / 'episodes.jsonl'}, {out / 'summary.csv'}, {out / 'report.md'}"
          + (f"; {n_err} episode(s) could not run" if n_err else ""), file=sys.stderr)
    return 1 if n_err else 0


def _command(files: list[str], planners: list[str], args: argparse.Namespace,
             sets: tuple[str, ...]) -> str:
    """The command line that reproduces this bench run."""
    parts = ["goanav", "bench", "--scenario", *files, "--planner", *planners,
             "--runs", str(args.runs), "--seed", str(args.seed), "--out", str(args.out)]
    if args.via_zenoh:
        parts.append("--via-zenoh")
    if args.perception != "tracked":
        parts += ["--perception", args.perception]
    for item in sets:
        parts += ["--set", item]
    return " ".join(shlex.quote(x) for x in parts)


def _bench_entry(args: argparse.Namespace) -> int:
    try:
        return bench(args)
    except UsageError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench", help="evaluate planners on scenarios over seeded runs (the paper's tables)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run every scenario with every planner for --runs seeded runs (run i "
        "uses seed S+i: it varies random layouts, obstacle speeds and sensor noise) and write "
        "DIR/episodes.jsonl (one line per episode), DIR/summary.csv (per scenario x planner), "
        "DIR/report.md (ours beside the paper's Tables 2 and 3) and DIR/figures/*.png. By "
        "default the cores run composed in worker processes; --via-zenoh runs the same "
        "episodes through the real services in lockstep (slower, same lines except the "
        "plan_ms timings). Lengths in the scenario's unit (cm), times in simulation s.",
        epilog="examples:\n"
        "  goanav bench --scenario deploy/scenarios/static30.yaml --planner goa --runs 50 --out out/bench\n"
        "  goanav bench --scenario deploy/scenarios/comparison.yaml --planner all --runs 50 --out out/t3\n"
        "  goanav bench --only static30:goa:7            # one episode line, reproduced alone\n"
        "  goanav bench --only static30:goa:7 --gif out/static30-goa-7.gif")
    p.add_argument("--scenario", nargs="+", action="extend", metavar="FILE",
                   help="scenario file(s) (YAML)")
    p.add_argument("--planner", nargs="+", action="extend", metavar="NAME",
                   help="planner name(s) as registered (goa, pso, ...; 'all' = every one; default goa)")
    p.add_argument("--runs", type=int, default=50, help="seeded runs per scenario x planner (default 50)")
    p.add_argument("--seed", type=int, default=1, help="seed of run 0; run i uses seed+i (default 1)")
    p.add_argument("--jobs", type=int, help="worker processes (default: all cores; 1 with --via-zenoh)")
    p.add_argument("--via-zenoh", action="store_true",
                   help="run each episode through the services (goanav up --lockstep) over Zenoh")
    p.add_argument("--out", metavar="DIR", help="output directory")
    p.add_argument("--only", metavar="SCENARIO:PLANNER:SEED",
                   help="run this one episode and print its line (SCENARIO: a name among the "
                        "--scenario files, or deploy/scenarios/NAME.yaml)")
    p.add_argument("--gif", nargs="?", const="", metavar="FILE.gif",
                   help="with --only: also write an animated GIF of the episode "
                        "(default DIR/SCENARIO-PLANNER-seedN.gif)")
    p.add_argument("--gif-knowledge", action="store_true",
                   help="with --gif: a second panel per frame with what the robot knew (the "
                        "laser returns, the tracks coloured static/moving/tentative with their "
                        "velocity arrows, the tracker's static returns) beside the truth")
    p.add_argument("--drive", choices=("holonomic", "unicycle"),
                   help="run every scenario with this robot drive (= --set "
                        "scenario:robot.drive=NAME; unicycle: a differential-drive base with "
                        "the scenario's max_omega / start_heading_deg or their defaults)")
    p.add_argument("--set", action="append", default=[], metavar="SERVICE:KEY=VALUE",
                   help="override a setting, e.g. --set planner:swarm_size=50 (services: "
                        "world [blocked_timeout, safety_distance], sensing, tracking, planner; "
                        "scenario:KEY=VALUE rewrites the scenario, e.g. scenario:robot.drive=unicycle)")
    p.add_argument("--perception", choices=("tracked", "truth"), default="tracked",
                   help="what the planner is given: the tracker's obstacles (tracked, the "
                        "default, as the services) or the true obstacles with their exact "
                        "velocities (truth: evaluation only, to tell tracker-caused failures "
                        "from planner-caused ones)")
    p.add_argument("--resume", action="store_true",
                   help="keep the episodes already in DIR/episodes.jsonl (same scenario, "
                        "planner, seed, --set items and perception) and run only the others")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="run the episodes on the Dask distributed cluster whose scheduler is "
                        "at ADDRESS (e.g. tcp://127.0.0.1:8786; docs/evaluation.md); default: "
                        "local worker processes")
    p.add_argument("--no-figures", action="store_true", help="do not draw figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_bench_entry)


def main(argv: list[str] | None = None) -> int:
    """``python -m services.evaluation.cli ARGS`` = ``goanav bench ARGS``."""
    ap = argparse.ArgumentParser(prog="goanav")
    register(ap.add_subparsers())
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(["bench", *argv])
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
