"""The ``depth_objects`` section of ``vlaskills bench``: the model-free depth detector.

Median and p95 of ``DepthObjectDetector.detect`` (supports, clusters, shapes) at
640x480 on three frames: a generated tabletop and a generated shelf with
sensor-like depth ("realistic": 2.5 mm at 1 m, holes, flying pixels) and the
Middlebury 2014 motorcycle resized to 640x480 (real ground-truth depth of a
cluttered garage: many more candidates). The target is a 30 ms median on a
generated frame. Run alone: ``python -m vlaskills.bench.depth_objects [--repeat N]``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np

from ..timing import RunContext
from ..types import Frame
from .measure import measure

__all__ = ["TARGET_MS", "depth_objects_bench", "format_depth_objects", "main"]

TARGET_MS = 30.0  # median on a generated 640x480 frame


def _frames() -> dict[str, Frame]:
    from ..eval.scenes import SceneSpec, generate_scene
    from ..samples import HEIGHT, WIDTH, middlebury_frame

    frames = {}
    for layout in ("tabletop", "shelf"):
        spec = SceneSpec(layout, seed=1, clutter="medium", noise=("realistic",), queries=0)
        frames[f"{layout} (generated, realistic depth)"] = generate_scene(spec)[0].frame
    frames["middlebury (real, resized)"] = middlebury_frame((WIDTH, HEIGHT))
    return frames


def depth_objects_bench(repeat: int = 20) -> dict[str, Any]:
    """Per frame: the detect latency summary, its CPU-time median, its stages' medians
    (wall clock) and what it found."""
    from ..perception_plugins.depth_objects import DepthObjectDetector

    detector = DepthObjectDetector()
    out: dict[str, Any] = {"target_ms": TARGET_MS, "cpus": os.cpu_count(), "frames": {}}
    if hasattr(os, "getloadavg"):
        out["load_average_1min"] = round(os.getloadavg()[0], 2)
    for name, frame in _frames().items():
        row: dict[str, Any] = {"size": [frame.width, frame.height]}
        row["detect"] = measure(partial(detector.detect, frame.rgb, frame=frame), repeat)
        stages: dict[str, list[float]] = {}
        cpu = []
        for _ in range(repeat):
            ctx = RunContext()
            start = time.process_time()
            found = detector.detect(frame.rgb, frame=frame, timings=ctx)
            cpu.append((time.process_time() - start) * 1000)
            for stage, ms in ctx.rounded().items():
                stages.setdefault(stage, []).append(ms)
        # CPU time of this process: what the wall clock reads on an unloaded machine
        # (single-threaded work), while other jobs share the cores
        row["cpu_median_ms"] = round(float(np.median(cpu)), 2)
        row["stages_median_ms"] = {k: round(float(np.median(v)), 2) for k, v in stages.items()}
        row["found"] = {label: found.labels.count(label) for label in sorted(set(found.labels))}
        out["frames"][name] = row
    return out


def format_depth_objects(section: Mapping[str, Any]) -> list[str]:
    lines = [
        f"depth_objects (target {section['target_ms']:.0f} ms median on a generated frame; "
        f"{section.get('cpus')} CPUs, load {section.get('load_average_1min', '?')}):"
    ]
    for name, row in section["frames"].items():
        d = row["detect"]
        stages = ", ".join(f"{k} {v:.1f}" for k, v in row["stages_median_ms"].items())
        lines.append(
            f"  {name} {row['size'][0]}x{row['size'][1]}: median {d['median_ms']:.1f} ms, "
            f"p95 {d['p95_ms']:.1f} ms, CPU median {row['cpu_median_ms']:.1f} ms ({stages}); "
            f"found {row['found']}"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="timed runs per frame")
    args = parser.parse_args(argv)
    print("\n".join(format_depth_objects(depth_objects_bench(args.repeat))))


if __name__ == "__main__":
    main()
