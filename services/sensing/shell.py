"""Sensing shell: subscribes to ``goanav/world/truth`` (newest only), publishes
``goanav/<robot>/scan``.

    goanav run sensing --scenario deploy/scenarios/static30.yaml --seed 3
    goanav run sensing --set sensor.noise_std=0.01 --set sensor.dropout=0.05

Sensor settings, lowest to highest precedence: the :class:`SensorSpec` defaults, the
scenario file's ``sensor:`` section (``scenario``), then the fields given under
``sensor`` in the settings (settings file, then ``--set sensor.FIELD=VALUE`` flags, then
``GOANAV_SENSING_SENSOR__FIELD`` environment variables). Only the ``sensor`` fields that
are actually given override: the others keep the scenario's values.

Run (shared/run.py): truth of another run is refused (``foreign_run``); scans and events
carry the run of the truth. Without a ``seed`` setting the noise stream is drawn from the
run seed the world announces on the truth (0 when it announces none).
"""
from __future__ import annotations

import logging
import math
import threading
from pathlib import Path
from typing import Any, ClassVar

import yaml
from pydantic import Field, ValidationError

from shared.bus import Bus
from shared.log import setup_logging
from shared.messages import Event, WorldTruth
from shared.node import install_stop_signals, open_bus, run_node
from shared.run import RunGate
from shared.scenario import SensorSpec
from shared.settings import ServiceSettings, SettingsError
from shared.topics import EVENTS, SCAN, TRUTH

from .core import SensingCore

log = logging.getLogger("goanav.sensing")


def load_sensor_section(path: str | Path) -> SensorSpec:
    """The ``sensor:`` mapping of a scenario YAML file as a SensorSpec (defaults when the
    file has no such section). Reads only that section, not the rest of the scenario."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise SettingsError(f"{p}: cannot read scenario: {exc}") from None
    if not isinstance(data, dict):
        raise SettingsError(f"{p}: a scenario file must be a mapping")
    section = data.get("sensor") or {}
    if not isinstance(section, dict):
        raise SettingsError(f"{p}: sensor: must be a mapping")
    try:
        return SensorSpec.model_validate(section)
    except ValidationError as exc:
        lines = [f"{p}: sensor.{'.'.join(str(x) for x in e['loc'])}: {e['msg']}" for e in exc.errors()]
        raise SettingsError("\n".join(lines)) from None


class Settings(ServiceSettings):
    """Settings of the sensing service."""

    service: ClassVar[str] = "sensing"

    scenario: Path | None = Field(None, description="scenario YAML file; its sensor: section "
                                  "gives the sensor defaults")
    seed: int | None = Field(None, description="run seed of the sensing.noise random stream; "
                             "default the seed the world announces on the truth")
    sensor: SensorSpec | None = Field(None, description="sensor fields overriding the "
                                      "scenario's (only the fields given are applied)")
    heading_deg: float = Field(0.0, description="sensor heading in the world frame, degrees "
                               "(with sensor.mount robot: its yaw on the robot)")
    report_period_s: float = Field(5.0, gt=0.0, description="at most one 'info' event per "
                                   "this many wall seconds when bad truth input was dropped")

    def sensor_spec(self) -> SensorSpec:
        """The effective sensor: defaults < scenario sensor: section < ``sensor`` fields given."""
        base = load_sensor_section(self.scenario) if self.scenario else SensorSpec()
        if self.sensor is None:
            return base
        given = self.sensor.model_dump(include=self.sensor.model_fields_set)
        return SensorSpec.model_validate({**base.model_dump(), **given})


class SensingNode:
    """Truth in, scan out. Reports dropped input (malformed truth, handler errors) as an
    ``info`` event on ``goanav/<robot>/events``, at most once per ``report_period_s``."""

    def __init__(self, bus: Bus, core: SensingCore, report_period_s: float = 5.0, *,
                 run: str = "", follow_seed: bool = False, silence_s: float = 10.0):
        self.bus, self.core = bus, core
        self.report_period_s = report_period_s
        self.follow_seed = follow_seed          # draw noise from the world's announced seed
        self.gate = RunGate(run, silence_s=silence_s, on_rebind=lambda old, new: self.restart())
        self.sub = bus.subscribe(TRUTH, self.gate.guard(self.on_truth), depth=1)  # newest only
        self.scan_pub = self.gate.publisher(bus, SCAN)
        self.event_pub = self.gate.publisher(bus, EVENTS)
        self._reported = 0
        self._last_report_s: float | None = None
        self._last_scan = None

    def restart(self) -> None:
        """A new run: the noise stream and the seq gate start afresh."""
        self.core.reset()
        self._last_scan = None

    def on_truth(self, truth: WorldTruth) -> None:
        if self.follow_seed and truth.seed is not None and truth.seed != self.core.seed:
            self.core.seed = truth.seed
            self.restart()
        scan = self.core.scan(truth)
        if scan is not None and truth.run:
            scan = scan.model_copy(update={"run": truth.run})
        if scan is not None:
            self._last_scan = scan
            self.scan_pub.put(scan)
        elif self._last_scan is not None and truth.seq >= 0 and truth.seq == self._last_scan.seq:
            # The world repeats a step (lockstep start-up: someone downstream may have
            # missed it): repeat the same scan, unchanged, so nothing downstream waits.
            self.scan_pub.put(self._last_scan)

    def dropped_input(self) -> dict[str, Any]:
        """Malformed truth payloads by reason, and handler errors, so far."""
        with self.bus.stats._lock:
            st = self.bus.stats.topics[self.sub.key]
            return {"malformed": dict(st.malformed), "handler_errors": st.handler_errors,
                    "stale_dropped": st.stale_dropped}

    def health_extra(self) -> dict[str, Any]:
        """The run this service serves, for health replies (``goanav status``)."""
        return self.gate.status()

    def status(self) -> dict[str, Any]:
        return {"counts": self.core.counts.as_dict(), "seed": self.core.seed,
                **self.gate.status(), **self.dropped_input()}

    def tick(self, now_s: float) -> None:
        """Called by run_node with the wall clock, s."""
        d = self.dropped_input()
        bad = sum(d["malformed"].values()) + d["handler_errors"]
        if bad == self._reported:
            return
        if self._last_report_s is not None and now_s - self._last_report_s < self.report_period_s:
            return
        self._reported, self._last_report_s = bad, now_s
        self.event_pub.put(Event(
            stamp=self.core.last_truth_stamp or 0.0, kind="info", source="sensing",
            detail=f"dropped {bad} bad truth message(s) so far",
            data=self.status()))


def main(settings: Settings, stop: threading.Event | None = None) -> int:
    """Run the sensing service until ``stop`` is set (or SIGINT / SIGTERM). Returns the
    exit code: 0 after a clean stop, 2 for bad settings, 1 when Zenoh cannot be opened."""
    slog = setup_logging("sensing", settings.log_level)
    try:
        spec = settings.sensor_spec()
        core = SensingCore(spec, seed=settings.seed or 0,
                           heading=math.radians(settings.heading_deg))
    except (SettingsError, ValueError) as exc:
        slog.error("%s", exc)
        return 2
    stop = stop or threading.Event()
    install_stop_signals(stop)
    bus = open_bus(settings, "sensing", slog)
    if bus is None:
        return 1
    with bus:
        node = SensingNode(bus, core, settings.report_period_s, run=settings.run,
                           follow_seed=settings.seed is None, silence_s=settings.run_silence_s)
        slog.info("sensing %s: %d beams over %.0f deg, range %s..%.3g, noise %.3g*r+%.3g, "
                  "dropout %.3g, rate %s, seed %s", SCAN.key(settings.robot), spec.beams,
                  spec.fov_deg, "R/3" if spec.range_min is None else f"{spec.range_min:.3g}",
                  spec.range_max, spec.noise_std, spec.noise_std_abs, spec.dropout,
                  spec.rate_hz or "every truth",
                  "the world's" if settings.seed is None else settings.seed)
        run_node(bus, node, stop)
        slog.info("stopped: %s", node.status())
    return 0
