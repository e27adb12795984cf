"""``vlaskills bench``: per-stage latency (median, p95) on real frames.

Stages: load (cold, once), preprocess, model, decode, segment (per segmenter),
pose, and end-to-end ``find``. For a composite detector (``fusion``) ``model``
is the sum of its members' bare forward passes. The headline ratios:

- ``find_vs_model``: end-to-end find (box masks, no depth) over the bare model
  forward pass(es) on the same tensor(s); ``pipeline_overhead`` = ratio - 1
  (target ≤ 0.15 on a 2-core CPU);
- ``pose_ms``: pose from a 640x480 mask + depth (target ≤ 5 ms).

The ``middlebury`` section measures on the Middlebury 2014 motorcycle frame:

- ``detectors``: each COCO/Open Images detector alone (nanodet, centernet,
  mobilenet_ssd: preprocess, model, decode, detect) and the configured
  detector's ``detect`` at 640x480, with its in-run per-member model times;
- ``find``: "the motorcycle" with box masks on the native 741x500 frame (RGB
  only, and with depth, so pose included), over the sum of its models' bare
  forward passes (``find_vs_model``, target ≤ 1.15); also per run, over the
  forward passes timed inside that same run (``find_vs_model_in_run``);
- ``zoom_miss``: a query the full frame misses ("the yellow bottle"): the
  tiled second look (config ``zoom``) timed on its own, and the whole find.
"""

from __future__ import annotations

import importlib.util
import itertools
import time
from collections.abc import Callable, Mapping, Sequence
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

__all__ = [
    "MIDDLEBURY_CALIBRATION",
    "format_report",
    "middlebury_frame",
    "run_bench",
    "sample_frame",
    "sample_photo",
]

WIDTH, HEIGHT = 640, 480
# scikit-image's stereo_motorcycle() docstring, at its native 741x500:
# f (px), cx, cy, doffs (px), baseline (mm); depth_mm = f * baseline / (disparity + doffs)
MIDDLEBURY_CALIBRATION = (994.978, 311.193, 254.877, 31.086, 193.001)
DETECTORS = ("nanodet", "centernet", "mobilenet_ssd")  # measured alone in ``middlebury``
FIND_QUERY = "the motorcycle"
MISS_QUERY = "the yellow bottle"  # too small for the full-frame pass: the zoom runs
FIND_VS_MODEL_TARGET = 1.15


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


def middlebury_frame(size: tuple[int, int] | None = None) -> Frame:
    """The Middlebury 2014 motorcycle left view with ground-truth depth and intrinsics.

    Native 741x500 when ``size`` is None; else resized to ``size`` = (width, height)
    (colour INTER_AREA, depth nearest, intrinsics scaled). Depth is metres, 0 where
    the disparity is unknown (inf).
    """
    import cv2
    from skimage import data

    left, _, disparity = data.stereo_motorcycle()
    f, cx, cy, doffs, baseline_mm = MIDDLEBURY_CALIBRATION
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = np.where(np.isfinite(disparity), f * baseline_mm / (disparity + doffs) / 1000, 0)
    depth = depth.astype(np.float32)
    h, w = left.shape[:2]
    k = CameraIntrinsics(f, f, cx, cy, w, h)
    rgb = np.ascontiguousarray(left)
    if size is not None and tuple(size) != (w, h):
        width, height = size
        k = k.scaled(width, height)
        rgb = cv2.resize(left, (width, height), interpolation=cv2.INTER_AREA)
        depth = cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
    return Frame(rgb=rgb, depth=depth, intrinsics=k)


def sample_frame() -> tuple[Frame, str]:
    """The Middlebury 2014 motorcycle frame (real RGB + ground-truth depth) at 640x480."""
    return middlebury_frame((WIDTH, HEIGHT)), "Middlebury 2014 motorcycle"


def _summary(samples: Sequence[float]) -> dict[str, float]:
    return {
        "median_ms": round(float(np.median(samples)), 3),
        "p95_ms": round(float(np.percentile(samples, 95)), 3),
        "runs": len(samples),
    }


def _measure(fn: Callable[[], Any], repeat: int, warmup: int = 2) -> dict[str, float]:
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - start) * 1000)
    return _summary(samples)


def _measure_staged(
    fn: Callable[[Timings], Any], repeat: int, warmup: int = 2
) -> tuple[dict[str, float], dict[str, list[float]], list[float], Any]:
    """Like :func:`_measure` for ``fn(timings)``: (summary, each stage's samples, the
    wall-clock samples, the last return value). A stage absent from a run counts 0."""
    for _ in range(warmup):
        fn(Timings())
    samples: list[float] = []
    runs: list[dict[str, float]] = []
    value = None
    for _ in range(repeat):
        timings = Timings()
        start = time.perf_counter()
        value = fn(timings)
        samples.append((time.perf_counter() - start) * 1000)
        runs.append(dict(timings.ms))
    names = dict.fromkeys(name for run in runs for name in run)
    stages = {name: [run.get(name, 0.0) for run in runs] for name in names}
    return _summary(samples), stages, samples, value


def _members(detector: Any, name: str) -> list[tuple[str, Any]]:
    """The staged (preprocess → forward → decode) models behind ``detector``: its fusion
    members, or the detector itself; empty when it has no bare forward pass."""
    members = getattr(detector, "members", None)
    if members:
        return [(n, m) for n, m in members if hasattr(m, "forward")]
    return [(name, detector)] if hasattr(detector, "forward") else []


def _forward_all(members: Sequence[tuple[str, Any]], rgb: np.ndarray) -> Callable[[], None]:
    """Every member's bare forward pass on its own preprocessed tensor of ``rgb``."""
    tensors = [(m, m.preprocess(rgb)) for _, m in members]

    def run() -> None:
        for member, tensor in tensors:
            member.forward(tensor)

    return run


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
    elif members := _members(detector, perception.config.detector.backend):
        # a composite detector: its members' bare forward passes, one after the other
        stages["model"] = _measure(_forward_all(members, photo.rgb), repeat)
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

    middlebury = middlebury_bench(perception, repeat)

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
        "middlebury": middlebury,
        "signature_graph": signature,
    }
    if importlib.util.find_spec("rclpy") and importlib.util.find_spec("vlaskills_interfaces"):
        from .ros.bench import ros_latency_bench

        report["ros"] = ros_latency_bench(
            duration_s=10.0, rate_hz=30.0, overrides=overrides, config_file=config_file
        )
    return report


def middlebury_bench(
    perception: Perception,
    repeat: int = 30,
    detectors: Sequence[str] = DETECTORS,
    find_query: str = FIND_QUERY,
    miss_query: str = MISS_QUERY,
) -> dict[str, Any]:
    """Detectors alone and fused at 640x480, find and the zoom pass at 741x500 (see the
    module docstring). A detector whose model is missing is reported, not measured."""
    from .config import override_config
    from .failures import SkillFailure, VlaskillsError

    resized = middlebury_frame((WIDTH, HEIGHT))
    native = middlebury_frame()
    config = perception.config
    out: dict[str, Any] = {
        "frame": "Middlebury 2014 motorcycle (scikit-image stereo_motorcycle, left view)",
        "native_size": [native.width, native.height],
        "detector_size": [WIDTH, HEIGHT],
    }

    # each detector alone at 640x480 (its own config section; shared with a fusion member)
    configured: Any = perception.detector
    shared = dict(getattr(configured, "members", None) or ())
    alone: dict[str, Any] = {}
    for name in detectors:
        try:
            det = shared.get(name) or perception.registry.create(
                "detector", RoleConfig(name, config.detector.params), perception.models
            )
            det.load()
        except VlaskillsError as exc:
            alone[name] = {"error": exc.message}
            continue
        row: dict[str, Any] = {}
        if hasattr(det, "forward"):
            tensor = det.preprocess(resized.rgb)
            outputs = det.forward(tensor)
            row["preprocess"] = _measure(partial(det.preprocess, resized.rgb), repeat)
            row["model"] = _measure(partial(det.forward, tensor), repeat)
            row["decode"] = _measure(partial(det.decode, outputs, WIDTH, HEIGHT), repeat)
        row["detect"] = _measure(partial(det.detect, resized.rgb), repeat)
        alone[name] = row
    out["detectors"] = alone

    # the configured detector's detect at 640x480, with its per-member stages in the run
    summary, in_run, _, _ = _measure_staged(
        lambda t: configured.detect(resized.rgb, timings=t), repeat
    )
    out["configured_detect"] = {
        "backend": config.detector.backend,
        "detect": summary,
        "stages": {k: _summary(v) for k, v in in_run.items()},
    }

    # find "the motorcycle" with box masks on the native frame
    box_only = perception.derive(replace(config, segmenter=RoleConfig("box")))
    members = _members(configured, config.detector.backend)
    forward = _measure(_forward_all(members, native.rgb), repeat) if members else None
    find: dict[str, Any] = {
        "query": find_query,
        "members": [n for n, _ in members],
        "forward_sum": forward,
        "find_vs_model_target": FIND_VS_MODEL_TARGET,
    }
    for key, frame in (("rgb", replace(native, depth=None)), ("rgbd", native)):
        summary, in_run, samples, result = _measure_staged(
            partial(_find_timed, box_only, frame, find_query), repeat
        )
        row = {"find": summary, "stages": {k: _summary(v) for k, v in in_run.items()}}
        if isinstance(result, SkillFailure):
            row["outcome"] = result.code.value
        else:
            target = result.target
            row["outcome"] = "found"
            row["target"] = {"label": target.label, "score": round(float(target.score), 3)}
        model = in_run.get("model")
        if forward:
            row["find_vs_model"] = round(summary["median_ms"] / forward["median_ms"], 3)
        if model and min(model) > 0:
            ratios = [a / b for a, b in zip(samples, model, strict=True)]
            row["find_vs_model_in_run"] = round(float(np.median(ratios)), 3)
        find[key] = row
    out["find"] = find

    # a miss of the full frame: the zoom pass's own time
    zoom = config.zoom
    runs = max(3, repeat // 3)
    summary, in_run, _, result = _measure_staged(
        partial(_find_timed, box_only, replace(native, depth=None), miss_query),
        runs,
        warmup=1,
    )
    out["zoom_miss"] = {
        "query": miss_query,
        "zoom_config": {
            "enabled": zoom.enabled,
            "grid": zoom.grid,
            "overlap": zoom.overlap,
            "budget_ms": zoom.budget_ms,
        },
        "outcome": result.code.value if isinstance(result, SkillFailure) else "found",
        "find": summary,
        "zoom": _summary(in_run["zoom"]) if "zoom" in in_run else None,
        "stages": {k: _summary(v) for k, v in in_run.items()},
    }
    if zoom.enabled:  # the same find with the zoom off: what the second look costs
        no_zoom = box_only.derive(override_config(box_only.config, ["zoom.enabled=false"]))
        out["zoom_miss"]["find_without_zoom"] = _measure(
            lambda: find_object(no_zoom, replace(native, depth=None), miss_query),
            runs,
            warmup=1,
        )
    return out


def _find_timed(perception: Perception, frame: Frame, query: str, timings: Timings) -> Any:
    return find_object(perception, frame, query, timings=timings)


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
    if "middlebury" in report:
        lines.extend(format_middlebury(report["middlebury"]))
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


def _cell(row: Mapping[str, Any] | None) -> str:
    if not row:
        return f"{'-':>10}{'-':>10}"
    return f"{row['median_ms']:>10.2f}{row.get('p95_ms', float('nan')):>10.2f}"


def format_middlebury(m: Mapping[str, Any]) -> list[str]:
    w, h = m["detector_size"]
    nw, nh = m["native_size"]
    width = 44  # the label column

    def line(label: str, row: Mapping[str, Any] | None, tail: str = "") -> str:
        return f"{label:<{width}}{_cell(row)}{tail}"

    lines = [f"{m['frame']}", f"{'':<{width}}{'median ms':>10}{'p95 ms':>10}"]
    lines.append(f"  each detector alone, {w}x{h}:")
    for name, row in m["detectors"].items():
        if "error" in row:
            lines.append(f"    {name}: not measured ({row['error']})")
            continue
        for stage in ("model", "detect"):
            if stage in row:
                lines.append(line(f"    {name} {stage}", row[stage]))
    c = m["configured_detect"]
    lines.append(line(f"  {c['backend']} detect, {w}x{h}", c["detect"]))
    for stage, row in c["stages"].items():
        if stage.startswith("model"):
            lines.append(line(f"    in the run: {stage}", row))
    f = m["find"]
    lines.append(f"  find '{f['query']}', box masks, {nw}x{nh}:")
    lines.append(line(f"    forward passes, {' + '.join(f['members'])}", f["forward_sum"]))
    for key, label in (("rgb", "RGB only"), ("rgbd", "RGB-D (with pose)")):
        row = f[key]
        lines.append(line(f"    find, {label}", row["find"], f"  → {row['outcome']}"))
        ratio = row.get("find_vs_model")
        in_run = row.get("find_vs_model_in_run")
        if ratio is not None:
            lines.append(
                f"      find / model {ratio:.3f} (target ≤ {f['find_vs_model_target']:.2f}); "
                f"per run, over its own forward passes: "
                f"{'-' if in_run is None else f'{in_run:.3f}'}"
            )
    z = m["zoom_miss"]
    cfg = z["zoom_config"]
    lines.append(
        f"  a full-frame miss, '{z['query']}' (zoom grid {cfg['grid']}, "
        f"budget {cfg['budget_ms']:.0f} ms) → {z['outcome']}:"
    )
    lines.append(line("    zoom pass", z["zoom"]))
    lines.append(line("    whole find", z["find"]))
    if "find_without_zoom" in z:
        lines.append(line("    whole find, zoom off", z["find_without_zoom"]))
    return lines
