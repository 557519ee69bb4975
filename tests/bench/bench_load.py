"""Load over Zenoh: scans at 10x the nominal rate into the real world (realtime), tracking
and planner processes behind a router in the bench process, the bench playing sensing
(the harness of ``tests/system/test_load.py``).

Two runs of ``duration_s`` (10 s, 5 s with ``quick``) after a 2 s warm-up: ``burst`` (the
10 scans of each world step back to back) and ``even`` (one scan every dt / 10). Figures
per run: scans offered during the load, the tracker's scan counters from its health reply
(received, handled, stale_dropped over the whole run), obstacle lists out during the
load, cmd messages per s (nominal 1 / dt = 10 Hz), the tracker's VmRSS growth from the end
of the warm-up to the end, MB, and latencies: scan published -> the obstacle list of that
seq received (processed scans only), odom received -> cmd of that seq received, ms.
"""
from __future__ import annotations

import socket
import sys
from typing import Any


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _figures(f: dict[str, Any]) -> dict[str, Any]:
    trk = f["tracker_scan"] or {}
    out: dict[str, Any] = {
        "scans_offered": f["scans_offered"],
        "scans_offered_hz": f["scans_offered"] / f["duration_s"],
        "tracker_scans_received": trk.get("received"),
        "tracker_scans_handled": trk.get("handled"),
        "tracker_scans_stale_dropped": trk.get("stale_dropped"),
        "obstacle_lists_out_hz": f["obstacles_out_during_load"] / f["duration_s"],
        "cmd_rate_hz": f["cmd_rate_hz"],
        "nominal_hz": f["nominal_hz"],
        "tracker_rss_after_warmup_mb": f["tracker_rss_after_warmup_mb"],
        "tracker_rss_growth_mb": f["tracker_rss_growth_mb"],
        "planner_rejected": (f["health"].get("planner") or {}).get("rejected"),
        "planner_stale_dropped": (f["health"].get("planner") or {}).get("stale_dropped"),
        "newest_tracked": f["newest_tracked"],
        "services_alive": ",".join(f["alive"]),
    }
    for name in ("scan_to_obstacles_ms", "odom_to_cmd_ms"):
        for q in ("p50", "p99"):
            out[f"{name.removesuffix('_ms')}_{q}_ms"] = f[name][q]
    return out


def run(quick: bool = False) -> dict[str, Any]:
    import zenoh

    from shared.zconfig import build_config, router_settings
    from tests.system.test_load import run_load

    duration = 5.0 if quick else 10.0
    out: dict[str, Any] = {}
    for mode, burst in (("burst", True), ("even", False)):
        ep = f"tcp/127.0.0.1:{_free_port()}"
        with zenoh.open(build_config(router_settings(ep))):
            try:
                out[mode] = _figures(run_load(ep, duration_s=duration, factor=10, warmup_s=2.0,
                                              burst=burst))
            except Exception as exc:  # a benchmark reports, it does not stop the others
                out[mode] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick="--quick" in sys.argv), indent=2, default=str))
