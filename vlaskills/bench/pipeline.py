"""``vlaskills bench``'s report: per-stage latency (median, p95) on real frames.

Stages: load (cold, once), preprocess, model, decode, segment (per segmenter),
pose, and end-to-end ``find``. For a composite detector (``fusion``) ``model``
is the sum of its members' bare forward passes. The headline ratios:

- ``find_vs_model``: end-to-end find (box masks, no depth) over the bare model
  forward pass(es) on the same tensor(s); ``pipeline_overhead`` = ratio - 1
  (target ≤ 0.15 on a 2-core CPU);
- ``pose_ms``: pose from a 640x480 mask + depth (target ≤ 5 ms).

The ``middlebury`` section (:mod:`.middlebury`) measures on the Middlebury 2014
motorcycle frame; ``signature_graph`` (:mod:`.signature`) the ONNX backends on
synthetic graphs; ``ros`` (:mod:`.ros`) the node on loopback, where ROS 2 is here.
"""

from __future__ import annotations

import importlib.util
import itertools
import time
from collections.abc import Sequence
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from ..backends import Segmenter
from ..config import RoleConfig
from ..perception.geometry import estimate_pose
from ..runtime import Perception
from ..samples import HEIGHT, WIDTH, sample_frame, sample_photo
from ..skills.find_object import find_object
from ..timing import RunContext
from ..tree import FindObject, run_tree
from ..types import Frame
from .measure import forward_all, measure, members_of
from .middlebury import format_middlebury, middlebury_bench

__all__ = ["format_report", "run_bench"]


def run_bench(
    perception: Perception,
    repeat: int = 30,
    image: str | None = None,
    overrides: Sequence[str] = (),
    config_file: str | None = None,
) -> dict[str, Any]:
    # the same frame runs again and again here: time the work, not per-frame cache hits
    perception = perception.uncached()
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
        stages["preprocess"] = measure(lambda: detector.preprocess(photo.rgb), repeat)
        stages["model"] = measure(lambda: detector.forward(tensor), repeat)
        stages["decode"] = measure(lambda: detector.decode(outputs, WIDTH, HEIGHT), repeat)
    elif members := members_of(detector, perception.config.detector.backend):
        # a composite detector: its members' bare forward passes, one after the other
        stages["model"] = measure(forward_all(members, photo.rgb), repeat)
    stages["detect"] = measure(lambda: detector.detect(photo.rgb), repeat)

    query = _bench_query(detector, photo)
    # the same detector instance, box masks: what find adds on top of the model itself
    box_only = perception.derive(replace(perception.config, segmenter=RoleConfig("box")))
    stages["find_box_masks"] = measure(lambda: find_object(box_only, photo, query), repeat)
    # the same find through a FindObject behaviour and the tree runner, measured next to
    # the direct call (before other models load and compete for the cores)
    stages["tree_find"] = measure(partial(_tree_find, box_only, photo, query), repeat)
    tree_overhead = stages["tree_find"]["median_ms"] - stages["find_box_masks"]["median_ms"]
    stages["find_configured"] = measure(
        lambda: find_object(perception, photo, query), max(3, repeat // 5), warmup=1
    )

    boxes = np.array([[160, 120, 480, 360]], dtype=np.float32)  # 25% of the frame
    for name in ("box", "depth", "grabcut", "u2netp"):
        segmenter: Segmenter = perception.backend_named("segmenter", name)
        segmenter.load()
        stages[f"segment_{name}"] = measure(
            partial(segmenter.segment, rgbd, boxes), max(3, repeat // 5), warmup=1
        )
    mask = np.zeros((HEIGHT, WIDTH), dtype=bool)
    mask[120:360, 160:480] = True
    stages["pose"] = measure(lambda: estimate_pose(rgbd, mask, perception.config.pose), repeat)

    middlebury = middlebury_bench(perception, repeat)

    from .signature import signature_graph_latency

    signature = signature_graph_latency(max(3, repeat // 3), models=perception.models)

    timings = RunContext()
    find_object(perception, photo, query, context=timings)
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
        "find_configured_label": (
            f"find_configured: the configured find on the photo ({photo_source}), its query "
            f"the detector's own top label '{query}' (the default find over the Middlebury "
            "eval queries: middlebury_default_find)"
        ),
        "middlebury": middlebury,
        "signature_graph": signature,
        "depth_objects": importlib.import_module(
            f"{__package__}.depth_objects"
        ).depth_objects_bench(max(5, repeat // 3)),
    }
    if importlib.util.find_spec("rclpy") and importlib.util.find_spec("vlaskills_interfaces"):
        from .ros import ros_latency_bench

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
    if "find_configured_label" in report:
        lines.append(report["find_configured_label"])
    if "middlebury" in report:
        lines.extend(format_middlebury(report["middlebury"]))
    if "ros" in report:
        from .ros import format_ros_report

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
