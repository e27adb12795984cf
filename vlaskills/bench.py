"""``vlaskills bench``: per-stage latency (median, p95) on a real 640x480 frame.

Stages: load (cold, once), preprocess, model, decode, segment (per segmenter),
pose, and end-to-end ``find``. The headline ratios:

- ``find_vs_model``: end-to-end find (box masks, no depth) over the bare model
  forward pass on the same tensor; ``pipeline_overhead`` = ratio - 1
  (target ≤ 0.15 on a 2-core CPU);
- ``pose_ms``: pose from a 640x480 mask + depth (target ≤ 5 ms).
"""

from __future__ import annotations

import importlib.util
import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from .backends import Segmenter
from .config import RoleConfig
from .perception.geometry import estimate_pose
from .runtime import Perception
from .skills.find_object import find_object
from .timing import Timings
from .tree import FindObject, run_tree
from .types import CameraIntrinsics, Frame

__all__ = ["format_report", "run_bench", "sample_frame", "sample_photo"]

WIDTH, HEIGHT = 640, 480


def sample_photo(image: str | None = None) -> tuple[Frame, str]:
    """A real photo at 640x480: ``image``, else scikit-image's coffee cup."""
    import cv2

    if image is not None:
        from .io import read_image

        rgb, source = read_image(image), image
    else:
        from skimage import data

        rgb, source = data.coffee(), "scikit-image coffee.png"
    return Frame(rgb=cv2.resize(rgb, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)), source


def sample_frame() -> tuple[Frame, str]:
    """The Middlebury 2014 motorcycle frame (real RGB + ground-truth depth) at 640x480."""
    import cv2
    from skimage import data

    left, _, disparity = data.stereo_motorcycle()
    f, cx, cy, doffs, baseline_mm = 994.978, 311.193, 254.877, 31.086, 193.001
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = np.where(np.isfinite(disparity), f * baseline_mm / (disparity + doffs) / 1000, 0)
    h, w = left.shape[:2]
    k = CameraIntrinsics(f, f, cx, cy, w, h).scaled(WIDTH, HEIGHT)
    rgb = cv2.resize(left, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)
    depth = cv2.resize(depth.astype(np.float32), (WIDTH, HEIGHT), interpolation=cv2.INTER_NEAREST)
    return Frame(rgb=rgb, depth=depth, intrinsics=k), "Middlebury 2014 motorcycle"


def _measure(fn: Callable[[], Any], repeat: int, warmup: int = 2) -> dict[str, float]:
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - start) * 1000)
    return {
        "median_ms": round(float(np.median(samples)), 3),
        "p95_ms": round(float(np.percentile(samples, 95)), 3),
        "runs": repeat,
    }


def run_bench(
    perception: Perception,
    repeat: int = 30,
    image: str | None = None,
    overrides: Sequence[str] = (),
    config_file: str | None = None,
) -> dict[str, Any]:
    photo, photo_source = sample_photo(image)
    rgbd, rgbd_source = sample_frame()
    detector: Any = perception.detector
    stages: dict[str, dict[str, float]] = {}

    start = time.perf_counter()
    detector.load()
    stages["load"] = {"median_ms": round((time.perf_counter() - start) * 1000, 1), "runs": 1}
    if hasattr(detector, "preprocess"):  # the three-stage split of the built-in detectors
        tensor = detector.preprocess(photo.rgb)
        outputs = detector.forward(tensor)
        stages["preprocess"] = _measure(lambda: detector.preprocess(photo.rgb), repeat)
        stages["model"] = _measure(lambda: detector.forward(tensor), repeat)
        stages["decode"] = _measure(lambda: detector.decode(outputs, WIDTH, HEIGHT), repeat)
    stages["detect"] = _measure(lambda: detector.detect(photo.rgb), repeat)

    query = _bench_query(detector, photo)
    # the same detector instance, box masks: what find adds on top of the model itself
    box_only = perception.derive(replace(perception.config, segmenter=RoleConfig("box")))
    stages["find_box_masks"] = _measure(lambda: find_object(box_only, photo, query), repeat)
    # the same find through a FindObject behaviour and the tree runner, measured next to
    # the direct call (before other models load and compete for the cores)
    stages["tree_find"] = _measure(partial(_tree_find, box_only, photo, query), repeat)
    tree_overhead = stages["tree_find"]["median_ms"] - stages["find_box_masks"]["median_ms"]
    stages["find_configured"] = _measure(
        lambda: find_object(perception, photo, query), max(3, repeat // 5), warmup=1
    )

    boxes = np.array([[160, 120, 480, 360]], dtype=np.float32)  # 25% of the frame
    for name in ("box", "depth", "grabcut", "u2netp"):
        segmenter: Segmenter = perception.backend_named("segmenter", name)
        segmenter.load()
        stages[f"segment_{name}"] = _measure(
            partial(segmenter.segment, rgbd, boxes), max(3, repeat // 5), warmup=1
        )
    mask = np.zeros((HEIGHT, WIDTH), dtype=bool)
    mask[120:360, 160:480] = True
    stages["pose"] = _measure(lambda: estimate_pose(rgbd, mask, perception.config.pose), repeat)

    from .perception_plugins.signature_bench import signature_graph_latency

    signature = signature_graph_latency(max(3, repeat // 3), models=perception.models)

    timings = Timings()
    find_object(perception, photo, query, timings=timings)
    model_ms = stages.get("model", stages["detect"])["median_ms"]
    ratio = stages["find_box_masks"]["median_ms"] / model_ms
    report: dict[str, Any] = {
        "frames": {
            "photo": photo_source,
            "rgbd": rgbd_source,
            "width": WIDTH,
            "height": HEIGHT,
            "query": query,
        },
        "detector": perception.config.detector.backend,
        "segmenter": perception.config.segmenter.backend,
        "stages": stages,
        "find_stage_breakdown_ms": timings.rounded(),
        "ratios": {
            "find_vs_model": round(ratio, 3),
            "pipeline_overhead": round(ratio - 1, 3),
            "pipeline_overhead_target": 0.15,
        },
        "pose_ms": stages["pose"]["median_ms"],
        "pose_target_ms": 5.0,
        "behaviour_overhead_ms": round(tree_overhead, 3),
        "behaviour_overhead_target_ms": 1.0,
        "signature_graph": signature,
    }
    if importlib.util.find_spec("rclpy") and importlib.util.find_spec("vlaskills_interfaces"):
        from .ros.bench import ros_latency_bench

        report["ros"] = ros_latency_bench(
            duration_s=10.0, rate_hz=30.0, overrides=overrides, config_file=config_file
        )
    return report


def _tree_find(perception: Perception, frame: Frame, query: str) -> None:
    """One FindObject behaviour run through the tree runner (setup, ticks, blackboard)."""
    namespace = f"bench_{next(_RUNS)}"
    run_tree(
        FindObject("find", namespace, query),
        perception,
        frame,
        namespace=namespace,
    )


_RUNS = itertools.count()


def _bench_query(detector: Any, frame: Frame) -> str:
    """The best-scoring label on the frame, so find does its whole path."""
    seen = detector.detect(frame.rgb)
    if len(seen) == 0:
        return "bottle"
    return str(seen.labels[int(np.argmax(seen.scores))]).lower()


def format_report(report: dict[str, Any]) -> str:
    frames = report["frames"]
    lines = [
        f"frames ({frames['width']}x{frames['height']}): photo {frames['photo']} "
        f"(query '{frames['query']}'), depth {frames['rgbd']}",
        f"detector: {report['detector']}, segmenter: {report['segmenter']}",
        f"{'stage':<18}{'median ms':>12}{'p95 ms':>10}",
    ]
    for name, row in report["stages"].items():
        p95 = row.get("p95_ms")
        lines.append(f"{name:<18}{row['median_ms']:>12.2f}{'' if p95 is None else f'{p95:10.2f}'}")
    r = report["ratios"]
    lines.append(
        f"find / model: {r['find_vs_model']:.3f} (pipeline overhead "
        f"{r['pipeline_overhead']:.1%}, target ≤ {r['pipeline_overhead_target']:.0%})"
    )
    lines.append(f"pose: {report['pose_ms']:.2f} ms (target ≤ {report['pose_target_ms']:.0f} ms)")
    lines.append(
        f"behaviour layer: +{report['behaviour_overhead_ms']:.3f} ms per skill run "
        f"(target ≤ {report['behaviour_overhead_target_ms']:.0f} ms)"
    )
    if "ros" in report:
        from .ros.bench import format_ros_report

        lines.append(format_ros_report(report["ros"]))
    signature = report.get("signature_graph")
    if signature:
        lines.append(f"{signature['label']} ({signature['note']}):")
        for backend, stages in signature["backends"].items():
            cells = ", ".join(
                f"{k} {v['median_ms']:.2f}" for k, v in stages.items() if isinstance(v, dict)
            )
            lines.append(f"  {backend}: {cells} ms")
    return "\n".join(lines)
