"""``goanav status``: which services are alive, and their health.

    goanav status                          # the newest live run's router (run file), else
                                           # tcp/127.0.0.1:7447; robot r1
    goanav status --router tcp/127.0.0.1:7447 --robot r1 --timeout 2 --json
    goanav status --set zenoh.profile=secure --set zenoh.identity=operator

Asks the router for the liveliness tokens ``goanav/<robot>/alive/**`` and queries
``goanav/<robot>/health/**``; prints one row per service instance (or JSON). Exit code 0
when at least one service answered, 1 when none did (or the router cannot be reached),
2 for bad settings.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any, ClassVar, TextIO

from shared.health import ServiceStatus, query_status
from shared.settings import ServiceSettings, SettingsError
from shared.zconfig import build_config

from ..run_cli import add_settings_args, find_run_router, settings_from_args

COLUMNS = ("SERVICE", "ALIVE", "PID", "HOST", "UPTIME_S", "IN", "OUT", "STALE", "MALFORMED",
           "REJECTED", "ERRORS", "LOOP_AGE_S", "RUN", "LAST_ERROR")


class Settings(ServiceSettings):
    """Settings of the status tool (the zenoh section matters: router, profile, identity)."""

    service: ClassVar[str] = "status"


def _counts(d: dict[str, int]) -> str:
    return ",".join(f"{k}={v}" for k, v in sorted(d.items())) if d else "0"


def _row(s: ServiceStatus) -> tuple[str, ...]:
    h = s.health
    if h is None:
        return (s.service, "yes" if s.alive else "no", "-", "-", "-", "-", "-", "-", "-", "-", "-",
                "-", "-", s.error)
    loop = "-" if h.loop_age_s is None else f"{h.loop_age_s:.2f}"
    return (h.service, "yes" if s.alive else "no", str(h.pid), h.host, f"{h.uptime_s:.1f}",
            str(h.messages_in), str(h.messages_out), str(h.stale_dropped), _counts(h.malformed),
            _counts(h.rejected), str(h.handler_errors + h.tick_errors), loop,
            str(h.extra.get("run") or "-"), (h.last_error or "")[:80])


def format_table(rows: list[ServiceStatus], robot: str, router: str) -> str:
    """The status as text: one line per service, then its counters per key expression."""
    lines = [f"robot {robot}: {sum(r.alive for r in rows)} live service(s) via {router}"]
    if not rows:
        return "\n".join(lines)
    cells = [COLUMNS, *(_row(r) for r in rows)]
    width = [max(len(c[i]) for c in cells) for i in range(len(COLUMNS))]
    lines += ["  ".join(c[i].ljust(width[i]) for i in range(len(COLUMNS))).rstrip() for c in cells]
    keyed = [(r.health.service, k, t) for r in rows if r.health for k, t in sorted(r.health.topics.items())]
    if keyed:
        lines.append("")
        lines.append("per key expression (in = received, out = published):")
        kw = max(len(k) for _, k, _ in keyed)
        sw = max(len(s) for s, _, _ in keyed)
        for svc, key, t in keyed:
            lines.append(f"  {svc.ljust(sw)}  {key.ljust(kw)}  in {t.received:>7}  handled "
                         f"{t.handled:>7}  out {t.published:>7}  stale {t.stale_dropped:>5}  "
                         f"malformed {_counts(t.malformed)}  rejected {_counts(t.rejected)}  "
                         f"errors {t.handler_errors}")
    return "\n".join(lines)


def as_json(rows: list[ServiceStatus], robot: str, router: str) -> dict[str, Any]:
    return {"robot": robot, "router": router, "services": [
        {"service": r.service, "alive": r.alive, "error": r.error,
         "health": r.health.model_dump(mode="json") if r.health else None} for r in rows]}


def status(settings: Settings, timeout_s: float, json_out: bool, out: TextIO | None = None,
           err: TextIO | None = None) -> int:
    """Print the status of ``settings.robot``'s services; the exit code (0, or 1 when none
    answered or the router cannot be reached)."""
    import zenoh

    out, err = out or sys.stdout, err or sys.stderr

    router = ",".join(settings.zenoh.connect)
    try:
        session = zenoh.open(build_config(settings.zenoh))
    except Exception as exc:  # zenoh raises its own error type
        print(f"goanav status: cannot reach the router {router}: {exc}", file=err)
        return 1
    with session:
        rows = query_status(session, settings.robot, timeout_s)
    if json_out:
        out.write(json.dumps(as_json(rows, settings.robot, router), indent=2) + "\n")
    else:
        out.write(format_table(rows, settings.robot, router) + "\n")
    out.flush()
    if not rows:
        print(f"goanav status: no service of robot {settings.robot} answered within "
              f"{timeout_s:g} s", file=err)
        return 1
    return 0


def _status(args: argparse.Namespace) -> int:
    if args.timeout <= 0:
        print("goanav status: --timeout must be positive", file=sys.stderr)
        return 2
    try:
        settings = settings_from_args(Settings, args)
        find_run_router(settings, "goanav status")
        if "connect_timeout_ms" not in settings.zenoh.model_fields_set:
            # do not wait the services' 10 s for a router that is not there
            settings.zenoh.connect_timeout_ms = int(args.timeout * 1000)
    except SettingsError as exc:
        print(f"goanav status: {exc}", file=sys.stderr)
        return 2
    return status(settings, args.timeout, args.json)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "status", help="list the live services and their health",
        description="List the services of a robot that hold a liveliness token "
        "(goanav/<robot>/alive/<service>) and print their health replies "
        "(goanav/<robot>/health/<service>): pid, host, uptime, messages in and out, stale "
        "drops, malformed payloads and handler rejections by reason, errors, the last "
        "error, and the same per key expression. Exit code 1 when nothing answers. "
        "Without --router (or zenoh.connect) it asks the router of the newest live run "
        "started by goanav up (its run file), else tcp/127.0.0.1:7447.",
        epilog="secure profile: --set zenoh.profile=secure --set zenoh.identity=operator")
    add_settings_args(p)
    p.add_argument("--timeout", type=float, default=2.0, metavar="S",
                   help="seconds to wait for the router and for the replies (default 2)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_status)
