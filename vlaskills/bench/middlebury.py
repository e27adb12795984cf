"""The ``middlebury`` section of ``vlaskills bench``: the Middlebury 2014 motorcycle frame.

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

from collections.abc import Mapping, Sequence
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from ..config import RoleConfig
from ..runtime import Perception
from ..samples import HEIGHT, WIDTH, middlebury_frame
from ..skills.find_object import find_object
from ..timing import RunContext
from ..types import Frame
from .measure import forward_all, measure, measure_staged, members_of, summarize

__all__ = ["DETECTORS", "format_middlebury", "middlebury_bench"]

DETECTORS = ("nanodet", "centernet", "mobilenet_ssd")  # measured alone in ``middlebury``
FIND_QUERY = "the motorcycle"
MISS_QUERY = "the yellow bottle"  # too small for the full-frame pass: the zoom runs
FIND_VS_MODEL_TARGET = 1.15


def middlebury_bench(
    perception: Perception,
    repeat: int = 30,
    detectors: Sequence[str] = DETECTORS,
    find_query: str = FIND_QUERY,
    miss_query: str = MISS_QUERY,
) -> dict[str, Any]:
    """Detectors alone and fused at 640x480, find and the zoom pass at 741x500 (see the
    module docstring). A detector whose model is missing is reported, not measured."""
    from ..config import override_config
    from ..failures import SkillFailure, VlaskillsError

    perception = perception.uncached()  # one frame again and again: time the work itself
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
            row["preprocess"] = measure(partial(det.preprocess, resized.rgb), repeat)
            row["model"] = measure(partial(det.forward, tensor), repeat)
            row["decode"] = measure(partial(det.decode, outputs, WIDTH, HEIGHT), repeat)
        row["detect"] = measure(partial(det.detect, resized.rgb), repeat)
        alone[name] = row
    out["detectors"] = alone

    # the configured detector's detect at 640x480, with its per-member stages in the run
    summary, in_run, _, _ = measure_staged(
        lambda t: configured.detect(resized.rgb, timings=t), repeat
    )
    out["configured_detect"] = {
        "backend": config.detector.backend,
        "detect": summary,
        "stages": {k: summarize(v) for k, v in in_run.items()},
    }

    # find "the motorcycle" with box masks on the native frame
    box_only = perception.derive(replace(config, segmenter=RoleConfig("box")))
    members = members_of(configured, config.detector.backend)
    forward = measure(forward_all(members, native.rgb), repeat) if members else None
    find: dict[str, Any] = {
        "query": find_query,
        "members": [n for n, _ in members],
        "forward_sum": forward,
        "find_vs_model_target": FIND_VS_MODEL_TARGET,
    }
    for key, frame in (("rgb", replace(native, depth=None)), ("rgbd", native)):
        summary, in_run, samples, result = measure_staged(
            partial(_find_timed, box_only, frame, find_query), repeat
        )
        row = {"find": summary, "stages": {k: summarize(v) for k, v in in_run.items()}}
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
    summary, in_run, _, result = measure_staged(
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
        "zoom": summarize(in_run["zoom"]) if "zoom" in in_run else None,
        "stages": {k: summarize(v) for k, v in in_run.items()},
    }
    if zoom.enabled:  # the same find with the zoom off: what the second look costs
        no_zoom = box_only.derive(override_config(box_only.config, ["zoom.enabled=false"]))
        out["zoom_miss"]["find_without_zoom"] = measure(
            lambda: find_object(no_zoom, replace(native, depth=None), miss_query),
            runs,
            warmup=1,
        )
    return out


def _find_timed(perception: Perception, frame: Frame, query: str, timings: RunContext) -> Any:
    return find_object(perception, frame, query, context=timings)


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
