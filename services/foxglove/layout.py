"""The Foxglove layout of the live view (deploy/foxglove-layout.json), built with the
foxglove-sdk's ``foxglove.layouts`` models: a 3D panel (top-down, following ``world``)
with every scene channel, the scan and the frames, beside plots of speed, clearance and
plan time from the ``/plots`` channel.

    python -m services.foxglove.layout --write deploy/foxglove-layout.json
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from .core import CH_PLAN, CH_PLOTS, CH_ROBOT, CH_SCAN, CH_TRACKS, CH_WORLD, WORLD_FRAME

DEFAULT = Path(__file__).resolve().parents[2] / "deploy" / "foxglove-layout.json"

PLOTS = (("speed", "speed, m/s"), ("clearance", "clearance, m"), ("plan_ms", "plan time, ms"),
         ("distance_to_target", "to target, m"))


def layout():
    import foxglove.layouts as fl

    scene = fl.BaseRendererSceneUpdateTopicSettings
    topics = {ch: scene(visible=True) for ch in (CH_WORLD, CH_ROBOT, CH_TRACKS, CH_PLAN)}
    topics[CH_SCAN] = fl.BaseRendererLaserScanTopicSettings(
        visible=True, point_size=4, color_mode="flat", flat_color="#e0301e")
    three_d = fl.ThreeDeePanel(title="goanav", config=fl.ThreeDeeConfig(
        follow_tf=WORLD_FRAME, fixed_frame=WORLD_FRAME, follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=3.0, phi=0.0,
                                            target_offset=(0.5, 0.5, 0.0)),
        layers={"grid": fl.BaseRendererGridLayerSettings(frame_id=WORLD_FRAME, size=10, divisions=100)},
        topics=topics))
    plots = [fl.SplitItem(content=fl.PlotPanel(title=label, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{CH_PLOTS}.{field}", label=label, timestamp_method="receiveTime")])))
        for field, label in PLOTS]
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=three_d),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=plots))]))


def layout_json() -> str:
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", metavar="FILE", nargs="?", const=str(DEFAULT), help="write the layout file")
    args = p.parse_args(argv)
    if args.write:
        Path(args.write).write_text(layout_json())
    else:
        print(layout_json(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
