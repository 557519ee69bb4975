"""Helpers: run the four services' main() in threads of this process, each with its own
Zenoh session on the test router, and record what a viewer sees."""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

from services import registry
from shared import messages as m
from shared.bus import ZenohBus
from shared.topics import EVENTS, ODOM
from shared.zconfig import build_config, client_settings

ORDER = ("world", "sensing", "tracking", "planner")


@dataclass
class Recording:
    odom: list[m.Odometry] = field(default_factory=list)
    events: list[m.Event] = field(default_factory=list)

    @property
    def outcome(self) -> m.Event | None:
        for e in self.events:
            if e.source == "world" and e.kind in ("success", "collision", "timeout", "blocked"):
                return e
        return None

    def trajectory(self) -> list[tuple[int, float, float]]:
        """(seq, x, y) once per step (the world may repeat step 0 at start-up)."""
        seen: dict[int, tuple[int, float, float]] = {}
        for o in self.odom:
            seen.setdefault(o.seq, (o.seq, o.x, o.y))
        return [seen[k] for k in sorted(seen)]


def settings_for(name: str, router: str, scenario: str, seed: int,
                 overrides: dict[str, dict[str, Any]] | None = None):
    cls = registry.load(name).Settings
    kw: dict[str, Any] = {"zenoh": client_settings(router).model_dump()}
    if "scenario" in cls.model_fields:
        kw["scenario"] = scenario
    if "seed" in cls.model_fields:
        kw["seed"] = seed
    if name == "world":
        kw.update(clock_mode="lockstep", exit_on_done=True)
    kw.update((overrides or {}).get(name, {}))
    return cls(**kw)


def run_pipeline(router: str, scenario: str, seed: int, wall_timeout_s: float = 120.0,
                 overrides: dict[str, dict[str, Any]] | None = None,
                 start_order: tuple[str, ...] = ORDER) -> Recording:
    """All four services in lockstep until the world's outcome (or the wall timeout)."""
    rec = Recording()
    stop = threading.Event()
    threads: dict[str, threading.Thread] = {}
    codes: dict[str, int] = {}
    with ZenohBus(build_config(client_settings(router)), name="recorder") as bus:
        bus.subscribe(ODOM, rec.odom.append, depth=1_000_000)
        bus.subscribe(EVENTS, rec.events.append, depth=10_000)
        try:
            for name in start_order:
                s = settings_for(name, router, scenario, seed, overrides)
                mod = registry.load(name)

                def target(mod=mod, s=s, name=name):
                    codes[name] = mod.main(s, stop=stop)

                t = threading.Thread(target=target, name=name, daemon=True)
                t.start()
                threads[name] = t
            deadline = time.monotonic() + wall_timeout_s
            bus.spin(until=lambda: rec.outcome is not None or time.monotonic() > deadline)
            bus.spin(duration=0.3)
        finally:
            stop.set()
            for t in threads.values():
                t.join(timeout=15)
    alive = [n for n, t in threads.items() if t.is_alive()]
    assert not alive, f"services did not stop: {alive}"
    assert all(c == 0 for c in codes.values()), codes
    return rec
