"""``goanav eval-tracking`` and ``goanav replay``."""
from __future__ import annotations

import argparse
import json
import math
import sys
import threading

from services.helpfmt import DefaultsHelpFormatter
from shared.settings import SettingsError, parse_set


def _params(items: list[str]) -> dict:
    flags = parse_set(items)
    from .core import TrackingParams

    unknown = set(flags) - set(TrackingParams.model_fields)
    if unknown:
        raise SettingsError(f"--set: not a tracking setting: {', '.join(sorted(unknown))}")
    TrackingParams(**flags)  # validate now, with a clear message
    return flags


def _eval(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from shared.scenario import ScenarioError

    from .evaluation import evaluate, format_report

    if args.bag:
        return _eval_bags(args)
    try:
        params = _params(args.set)
        result = evaluate(args.scenario, seed=args.seed, noise=args.noise, steps=args.steps,
                          policy=args.policy, params=params, gate=args.gate,
                          matching=args.matching,
                          progress=not args.no_progress and not args.quiet)
    except (SettingsError, ScenarioError, ValidationError, ValueError) as exc:
        print(f"goanav eval-tracking: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result, allow_nan=False, default=str))
    else:
        print(format_report(result))
    return 0


def _eval_bags(args: argparse.Namespace) -> int:
    """eval-tracking on recorded bags with a labels file: per bag and in all."""
    from pathlib import Path

    from .labels import LabelError, combine, evaluate_bag, load_labels
    from .replay import ReplayError, ReplayStats, first_scan_topic, iter_bag_scans

    if not args.labels:
        return _walkers(args)
    try:
        params = _params(args.set)
        labels = load_labels(args.labels)
        results = {}
        for bag in args.bag:
            name = Path(bag).name
            mine = [lab for lab in labels if lab.bag in (None, name)]
            topic = args.topic or first_scan_topic(bag)
            st = ReplayStats()
            scans = iter_bag_scans(bag, topic, stats=st, laser_offset=args.laser_offset)
            r = evaluate_bag(scans, mine, t0=None if any(lab.scan_index is not None
                                                         for lab in mine) else _t0(bag, topic),
                             params=params)
            r.pop("per_scan")
            r["scans"], r["negative_ranges"] = st.scans, st.negative_ranges
            results[name] = r
    except (SettingsError, LabelError, ReplayError, ValueError) as exc:
        print(f"goanav eval-tracking: {exc}", file=sys.stderr)
        return 2
    out = {"recordings": results, "all": combine(results)}
    if args.json:
        print(json.dumps(out, allow_nan=False, default=str))
    else:
        for name, r in {**results, "all": out["all"]}.items():
            print(f"{name}: " + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                                          for k, v in r.items()))
    return 0


def _walkers(args: argparse.Namespace) -> int:
    """eval-tracking on unlabelled bags: the walker check (``walkers.py``), per bag."""
    from pathlib import Path

    from .replay import ReplayError, first_scan_topic, iter_bag_scans
    from .walkers import check_walkers, format_walkers

    try:
        params = _params(args.set)
        results = {}
        for bag in args.bag:
            topic = args.topic or first_scan_topic(bag)
            scans = iter_bag_scans(bag, topic, laser_offset=args.laser_offset)
            results[Path(bag).name] = check_walkers(scans, params)
    except (SettingsError, ReplayError, ValueError) as exc:
        print(f"goanav eval-tracking: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({"recordings": results}, allow_nan=False, default=str))
    else:
        for name, r in results.items():
            print(format_walkers(name, {k: v for k, v in r.items() if k != "per_walker"}))
    return 0


def _t0(bag: str, topic: str) -> float:
    """The absolute header stamp of the bag's first scan, s."""
    from .replay import first_scan_stamp

    return first_scan_stamp(bag, topic)


def _pose(text: str) -> tuple[float, float, float]:
    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--pose {text!r}: expected x,y,theta") from None
    if len(parts) == 2:
        parts.append(0.0)
    if len(parts) != 3 or not all(math.isfinite(v) for v in parts):
        raise argparse.ArgumentTypeError(f"--pose {text!r}: expected x,y,theta (finite)")
    return parts[0], parts[1], parts[2]


def _replay(args: argparse.Namespace) -> int:
    from .replay import ReplayError, ReplayStats, iter_bag_scans, publish_scans

    odom = None if args.no_odom else (args.odom_topic or "auto")
    stats = ReplayStats()
    scans = iter_bag_scans(args.bag, topic=args.topic, pose=args.pose, odom_topic=odom,
                           stats=stats, laser_offset=args.laser_offset)
    try:
        if args.summary:
            from .evaluation import bag_summary

            params = _params(args.set)
            print(json.dumps(bag_summary(scans, params), allow_nan=False))
        else:
            if args.set:
                print("goanav replay: --set goes with --summary (the tracker runs elsewhere)",
                      file=sys.stderr)
                return 2
            n = _publish(args, scans, publish_scans)
            print(f"published {n} scans on the scan topic of robot {args.robot}", file=sys.stderr)
    except (ReplayError, SettingsError, ValueError) as exc:
        print(f"goanav replay: {exc}", file=sys.stderr)
        return 2
    print(f"replay: {stats.scans} scans over {stats.duration_s:.1f} s, pose from "
          f"{stats.odom_topic or 'the fixed --pose'}"
          + (f", skipped {stats.skipped}" if stats.skipped else ""), file=sys.stderr)
    return 0


def _publish(args: argparse.Namespace, scans, publish_scans) -> int:
    from shared.bus import ZenohBus
    from shared.node import install_stop_signals
    from shared.topics import SCAN
    from shared.zconfig import DEFAULT_ROUTER, build_config, client_settings

    stop = threading.Event()
    install_stop_signals(stop)
    cfg = build_config(client_settings(args.router or DEFAULT_ROUTER))
    with ZenohBus(cfg, robot=args.robot, name="replay") as bus:
        pub = bus.publisher(SCAN)
        return publish_scans(scans, pub.put, rate=args.rate, fast=args.fast, stop=stop)


def register(sub: argparse._SubParsersAction) -> None:
    e = sub.add_parser(
        "eval-tracking", help="score the tracker against ground truth (no Zenoh)",
        description="Run a scenario's world, its simulated laser and the tracker (both "
        "classifiers, kalman and rings, on the same scans) in one process and score the "
        "confirmed tracks against the world truth (matched persistently, CLEAR MOT): "
        "static/moving accuracy (tracks older than 3 scans), position and velocity RMSE "
        "(with breakdowns: observed obstacles, steady motion), identity switches, missed "
        "and false tracks, scan time p50/p99. The robot drives toward the target with a simple "
        "reactive rule (pushed away from obstacles, using the truth); when an episode "
        "ends the next starts with the next seed. See docs/tracking.md.",
        formatter_class=DefaultsHelpFormatter)
    src = e.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenario", metavar="FILE", help="scenario YAML file")
    src.add_argument("--bag", metavar="FILE", action="append",
                     help="a recorded bag instead (repeatable; with --labels)")
    e.add_argument("--labels", metavar="FILE", help="labels of the bags: CSV/JSON of time, id, "
                   "x, y[, frame] (m), or the leg_tracker legs.csv (docs/tracking.md); without "
                   "labels, a bag gets the walker check (walkers moving within 0.5 s, walls static)")
    e.add_argument("--topic", default=None, help="the bags' LaserScan topic (default: the first)")
    e.add_argument("--laser-offset", type=_pose, default=None, metavar="X,Y,YAW",
                   help="the laser's pose on the robot where a bag has no tf (m, m, rad)")
    e.add_argument("--seed", type=int, default=None, help="run seed (default: the scenario's)")
    e.add_argument("--noise", type=float, default=0.01,
                   help="laser range noise std, fraction of the range")
    e.add_argument("--steps", type=int, default=600, help="scans to score")
    e.add_argument("--policy", choices=("reactive", "straight", "still"), default="reactive",
                   help="how the harness drives the robot")
    e.add_argument("--gate", type=float, default=3.0,
                   help="match gate: track to true centre, beyond the obstacle's circumradius, "
                   "length unit")
    e.add_argument("--matching", choices=("persistent", "frame"), default="persistent",
                   help="track-to-truth matching: persistent (CLEAR MOT: last scan's pairs "
                   "kept while within the gate, the rest by Hungarian assignment) or frame "
                   "(Hungarian assignment of each scan on its own, the definition before)")
    e.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="a tracking setting, e.g. --set accel_std=1.5; repeatable")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    e.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    e.set_defaults(func=_eval)

    r = sub.add_parser(
        "replay", help="publish a ROS bag's laser scans on goanav/<robot>/scan",
        description="Read the sensor_msgs/LaserScan messages of a ROS 1 or ROS 2 bag (rosbags) "
        "and publish them on goanav/<robot>/scan, at the recorded speed (--rate) or as fast as "
        "possible (--fast). Stamps start at 0, seq counts from 0. The sensor pose is the bag's "
        "odometry (interpolated to the scan's stamp) composed with the laser's mounting "
        "offset (the bag's /tf and /tf_static, else --laser-offset), else --pose. Lengths stay in "
        "the bag's unit (m; the scans say unit m and the tracker takes it from them). --summary runs the tracker "
        "here instead (no Zenoh) and prints what it saw as JSON.",
        formatter_class=DefaultsHelpFormatter)
    r.add_argument("bag", metavar="FILE.bag", help="bag file (ROS 1 .bag, or a ROS 2 bag)")
    r.add_argument("--topic", default="/scan", help="LaserScan topic in the bag")
    speed = r.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=float, default=1.0, help="times the recorded speed")
    speed.add_argument("--fast", action="store_true", help="as fast as possible")
    r.add_argument("--pose", type=_pose, default=(0.0, 0.0, 0.0), metavar="X,Y,THETA",
                   help="fixed sensor pose (m, m, rad) when the bag has no odometry")
    r.add_argument("--laser-offset", type=_pose, default=None, metavar="X,Y,YAW",
                   help="the laser's pose on the robot (m, m, rad) where the bag has no tf "
                   "from the odometry's base frame to the scan's frame")
    r.add_argument("--odom-topic", default=None, metavar="TOPIC",
                   help="odometry topic (default: the bag's first nav_msgs/Odometry topic)")
    r.add_argument("--no-odom", action="store_true", help="ignore the bag's odometry")
    r.add_argument("--robot", default="r1", help="robot id in the key expression")
    r.add_argument("--router", metavar="ENDPOINT", default=None,
                   help="Zenoh router to connect to (default tcp/127.0.0.1:7447)")
    r.add_argument("--summary", action="store_true",
                   help="run the tracker in this process and print a JSON summary")
    r.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="tracking setting for --summary")
    r.set_defaults(func=_replay)
