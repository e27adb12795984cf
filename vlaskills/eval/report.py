"""Summaries of an evaluation run: one JSON-ready mapping, a markdown table, threshold checks.

Metric paths (for thresholds and CI) are the summary's keys joined by "/", e.g.
``pose/by_noise/realistic/surface_error_mm/median`` or ``grounding/accuracy``.
Pose statistics cover the objects within ``POSE_RANGE_M`` of the camera and at
most ``POSE_MAX_OCCLUSION`` occluded (the issue's "0.5-1.5 m"); the plots show
every object.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .cases import SHAPES
from .metrics import OUTCOMES
from .noise import NOISE_PRESETS
from .runner import (
    DetectionRecord,
    EvalRun,
    ObjectDetection,
    PoseRecord,
    QueryRecord,
    noise_of,
)

__all__ = [
    "GROUNDING_KINDS",
    "LOCATE_MAX_OCCLUSION",
    "POSE_MAX_OCCLUSION",
    "POSE_RANGE_M",
    "check_thresholds",
    "lookup",
    "summarise",
    "to_markdown",
    "write_report",
]

POSE_RANGE_M = (0.5, 1.5)
POSE_MAX_OCCLUSION = 0.3
# class-agnostic recall counts the objects at most this occluded (a detection on a more
# occluded one is still correct for precision)
LOCATE_MAX_OCCLUSION = 0.3
# queries that need attributes, relations or selectors resolved (not just a noun)
GROUNDING_KINDS = ("colour", "absent_colour", "relation", "superlative", "position")
_CORRECT = ("correct_target", "correct_failure")


def _stats(values: Iterable[float | None]) -> dict[str, float | int | None]:
    data = np.array([v for v in values if v is not None], dtype=np.float64)
    if data.size == 0:
        return {"n": 0, "median": None, "p90": None, "mean": None, "max": None}
    return {
        "n": int(data.size),
        "median": round(float(np.median(data)), 3),
        "p90": round(float(np.percentile(data, 90)), 3),
        "mean": round(float(data.mean()), 3),
        "max": round(float(data.max()), 3),
    }


def _outcomes(records: Sequence[QueryRecord]) -> dict[str, Any]:
    counts = Counter(r.outcome for r in records)
    correct = sum(counts[o] for o in _CORRECT)
    return {
        "count": len(records),
        "accuracy": round(correct / len(records), 4) if records else None,
        "outcomes": {o: counts[o] for o in OUTCOMES},
    }


def _grouped(records: Sequence[QueryRecord], key: Any) -> dict[str, Any]:
    groups: dict[str, list[QueryRecord]] = {}
    for r in records:
        groups.setdefault(str(key(r)), []).append(r)
    order = {name: i for i, name in enumerate(NOISE_PRESETS)}  # presets in order, then by name
    names = sorted(groups, key=lambda n: (order.get(n, len(order)), n))
    return {name: _outcomes(groups[name]) for name in names}


def _pose_group(records: Sequence[PoseRecord]) -> dict[str, Any]:
    ok = [r for r in records if r.failure is None]
    by_shape = {
        shape: _stats(r.shape_centre_error_mm for r in ok if r.shape == shape)
        for shape in sorted({r.shape for r in ok})
    }
    return {
        "objects": len(records),
        "failures": dict(Counter(r.failure for r in records if r.failure)),
        "surface_error_mm": _stats(r.surface_error_mm for r in ok),
        "centre_error_mm": _stats(r.centre_error_mm for r in ok),
        "shape_centre_error_mm": _stats(r.shape_centre_error_mm for r in ok),
        "shape_centre_error_mm_by_shape": by_shape,
        "principal_axis_error_deg": _stats(r.principal_axis_error_deg for r in ok),
        "fitted_axis_error_deg": _stats(r.fitted_axis_error_deg for r in ok),
        "box_rotation_error_deg": _stats(r.rotation_error_deg for r in ok if r.shape == "box"),
    }


def _in_scope(r: PoseRecord) -> bool:
    low, high = POSE_RANGE_M
    return low <= r.distance_m <= high and r.occlusion <= POSE_MAX_OCCLUSION


def _recall(objects: Sequence[ObjectDetection]) -> float | None:
    return round(sum(o.detected for o in objects) / len(objects), 4) if objects else None


def _located(records: Sequence[DetectionRecord]) -> dict[str, Any]:
    """Class-agnostic figures of some detection frames: is each object held by some
    detection (recall over objects at most LOCATE_MAX_OCCLUSION occluded), does each
    detection hold some labelled object (precision), and, for the found objects with
    a labelled shape, is the detection's label that shape (a shape detector's)."""
    objects = [o for d in records for o in d.objects]
    visible = [o for o in objects if (o.occlusion or 0.0) <= LOCATE_MAX_OCCLUSION]
    answers = sum(len(d.detections) for d in records)
    on_objects = sum(d.on_objects for d in records)
    shaped = [
        o
        for o in objects
        if o.localised and o.shape is not None and o.found_label in (*SHAPES, "object")
    ]
    return {
        "frames": len(records),
        "objects": len(visible),
        "found": sum(o.localised for o in visible),
        "recall": _recall_of(visible),
        "answers": answers,
        "on_objects": on_objects,
        "precision": round(on_objects / answers, 4) if answers else None,
        "shaped": len(shaped),
        "shape_accuracy": round(sum(o.found_label == o.shape for o in shaped) / len(shaped), 4)
        if shaped
        else None,
    }


def _recall_of(objects: Sequence[ObjectDetection]) -> float | None:
    return round(sum(o.localised for o in objects) / len(objects), 4) if objects else None


def _located_groups(run: EvalRun) -> dict[str, Any]:
    """:func:`_located` over all frames, per noise preset, per clutter level, and both."""
    groups: dict[str, list[DetectionRecord]] = {}
    for d in run.detections:
        noise = str(d.tags.get("noise", "untagged"))
        clutter = str(d.tags.get("clutter", "untagged"))
        for key in (f"noise: {noise}", f"clutter: {clutter}", f"{noise}, {clutter}"):
            groups.setdefault(key, []).append(d)
    return {
        "max_occlusion": LOCATE_MAX_OCCLUSION,
        "all": _located(run.detections),
        "groups": {key: _located(groups[key]) for key in sorted(groups)},
    }


def _detection(run: EvalRun) -> dict[str, Any]:
    tp = sum(d.true_positives for d in run.detections)
    fp = sum(d.false_positives for d in run.detections)
    missed = sum(d.missed for d in run.detections)
    missed_known = sum(d.missed_in_vocabulary for d in run.detections)
    objects = [o for d in run.detections for o in d.objects]
    by_class: dict[str, Any] = {}
    for name in sorted({o.label for o in objects}):
        group = [o for o in objects if o.label == name]
        labels = sorted({label for o in group for label in o.labels})
        by_class[name] = {
            "objects": len(group),
            "detected": sum(o.detected for o in group),
            "recall": _recall(group),
            "known": bool(labels),  # some detector label is this class
            "labels": labels,
        }
    return {
        "iou": 0.5,
        "score_threshold": run.score_threshold,
        "frames": len(run.detections),
        "objects": tp + missed,
        "known_objects": tp + missed_known,
        "true_positives": tp,
        "false_positives": fp,
        "missed": missed,
        "precision": round(tp / (tp + fp), 4) if tp + fp else None,
        "recall": round(tp / (tp + missed), 4) if tp + missed else None,
        # over the objects whose class some detector label is (the text matcher's
        # non-weak matches of the class name on the detector's vocabulary)
        "recall_in_vocabulary": round(tp / (tp + missed_known), 4) if tp + missed_known else None,
        "by_class": by_class,
        "located": _located_groups(run),
        "by_frame": {
            d.frame: {
                "objects": d.true_positives + d.missed,
                "known_objects": d.true_positives + d.missed_in_vocabulary,
                "true_positives": d.true_positives,
                "false_positives": d.false_positives,
                "missed": d.missed,
                "recall": _recall(d.objects),
                "recall_in_vocabulary": _recall([o for o in d.objects if o.known]),
                "detections": [
                    {"label": label, "score": score, "bbox": list(box), "object": obj}
                    for label, score, box, obj in d.detections
                ],
                "missed_objects": [
                    {"object": o.object_id, "label": o.label, "known": o.known}
                    for o in d.objects
                    if not o.detected
                ],
            }
            for d in run.detections
        },
    }


def _latency(run: EvalRun) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for skill in sorted({q.skill for q in run.queries}):
        values = [q.latency_ms for q in run.queries if q.skill == skill]
        out[skill] = {
            "n": len(values),
            "median": round(float(np.median(values)), 2),
            "p95": round(float(np.percentile(values, 95)), 2),
            "max": round(float(np.max(values)), 2),
        }
    if run.poses:
        out["estimate_pose"] = {
            "n": len(run.poses),
            "median": round(float(np.median([p.latency_ms for p in run.poses])), 3),
        }
    stages: dict[str, list[float]] = {}
    for q in run.queries:
        for stage, ms in q.stages_ms.items():
            stages.setdefault(stage, []).append(ms)
    out["stages_median"] = {k: round(float(np.median(v)), 3) for k, v in sorted(stages.items())}
    return out


def summarise(
    run: EvalRun, thresholds: Mapping[str, Mapping[str, float]] | None = None
) -> dict[str, Any]:
    """The whole run as one JSON-ready mapping (with ``checks`` when thresholds are given)."""
    generated = [q for q in run.queries if q.tags.get("source") == "generated"]
    grounding = [q for q in generated if q.kind in GROUNDING_KINDS]
    grasps = [q.grasp for q in run.queries if q.grasp is not None and q.outcome == "correct_target"]
    present = {noise_of(r) for r in run.poses}
    noises = [n for n in NOISE_PRESETS if n in present] + sorted(present - set(NOISE_PRESETS))
    summary: dict[str, Any] = {
        "dataset": run.dataset,
        "frames": run.frames,
        "elapsed_s": round(run.elapsed_s, 2),
        "queries": {
            **_outcomes(run.queries),
            "by_kind": _grouped(run.queries, lambda r: r.kind),
            "by_source": _grouped(run.queries, lambda r: r.tags.get("source", "")),
            "by_noise": _grouped(generated, noise_of),
            # frames read from files (not generated), one group each
            "by_frame": _grouped(
                [q for q in run.queries if q.tags.get("source") != "generated"],
                lambda r: r.frame,
            ),
        },
        "grounding": {**_outcomes(grounding), "kinds": list(GROUNDING_KINDS)},
        "detection": _detection(run),
        "pose": {
            "range_m": list(POSE_RANGE_M),
            "max_occlusion": POSE_MAX_OCCLUSION,
            "by_noise": {
                n: _pose_group([r for r in run.poses if noise_of(r) == n and _in_scope(r)])
                for n in noises
            },
            "all_objects": _pose_group(run.poses),
        },
        "grasp": {
            "checked": len(grasps),
            "valid_rate": round(sum(g.valid for g in grasps) / len(grasps), 4) if grasps else None,
            "inside_rate": round(sum(g.inside for g in grasps) / len(grasps), 4)
            if grasps
            else None,
            "width_ok_rate": round(sum(g.width_ok for g in grasps) / len(grasps), 4)
            if grasps
            else None,
        },
        "latency_ms": _latency(run),
    }
    if thresholds:
        checks = check_thresholds(summary, thresholds)
        summary["checks"] = checks
        summary["passed"] = all(c["passed"] for c in checks)
    return summary


def lookup(summary: Mapping[str, Any], path: str) -> Any:
    """The value at a "/"-separated metric path, or None when it is absent."""
    node: Any = summary
    for key in path.split("/"):
        if not isinstance(node, Mapping) or key not in node:
            return None
        node = node[key]
    return node


def check_thresholds(
    summary: Mapping[str, Any], thresholds: Mapping[str, Mapping[str, float]]
) -> list[dict[str, Any]]:
    """One check per threshold: {"metric", "value", "max"|"min", "passed"} (absent fails).

    A bound may carry a "note" (why it sits where it does); it is copied into the check.
    """
    checks = []
    for path, bound in sorted(thresholds.items()):
        value = lookup(summary, path)
        passed = isinstance(value, (int, float))
        if passed and "max" in bound:
            passed = value <= bound["max"]
        if passed and "min" in bound:
            passed = value >= bound["min"]
        checks.append({"metric": path, "value": value, **dict(bound), "passed": bool(passed)})
    return checks


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def to_markdown(summary: Mapping[str, Any]) -> str:
    """A human-readable summary: queries, grounding, detection, pose, grasp, latency."""
    lines = [f"# vlaskills eval: {summary['dataset']}", ""]
    lines += [f"{summary['frames']} frames in {summary['elapsed_s']} s.", ""]
    lines += ["## Queries", "", "| group | n | accuracy | " + " | ".join(OUTCOMES) + " |"]
    lines += ["|---" * (3 + len(OUTCOMES)) + "|"]
    q = summary["queries"]
    rows = [("all", q), ("grounding (generated)", summary["grounding"])]
    rows += [(f"kind: {k}", v) for k, v in q["by_kind"].items()]
    rows += [(f"source: {k}", v) for k, v in q["by_source"].items()]
    rows += [(f"noise: {k}", v) for k, v in q["by_noise"].items()]
    rows += [(f"frame: {k}", v) for k, v in q.get("by_frame", {}).items()]
    for name, group in rows:
        counts = " | ".join(str(group["outcomes"][o]) for o in OUTCOMES)
        lines.append(f"| {name} | {group['count']} | {_fmt(group['accuracy'])} | {counts} |")
    d = summary["detection"]
    lines += ["", f"## Detection (IoU {d['iou']}, score >= {d['score_threshold']})", ""]
    lines += [
        "| frames | objects | known classes | TP | FP | missed | precision | recall "
        "| recall (known classes) |"
    ]
    lines += ["|---" * 9 + "|"]
    lines.append(
        f"| {d['frames']} | {d['objects']} | {d['known_objects']} | {d['true_positives']} | "
        f"{d['false_positives']} | {d['missed']} | {_fmt(d['precision'])} | "
        f"{_fmt(d['recall'])} | {_fmt(d['recall_in_vocabulary'])} |"
    )
    if d["by_class"]:
        lines += ["", "| class | objects | detected | recall | detector labels |"]
        lines += ["|---|---|---|---|---|"]
        for name, c in d["by_class"].items():
            labels = ", ".join(c["labels"]) or "none (unknown class)"
            lines.append(
                f"| {name} | {c['objects']} | {c['detected']} | {_fmt(c['recall'])} | {labels} |"
            )
    located = d.get("located")
    if located and located["all"]["frames"]:
        lines += [
            "",
            f"### Where the objects are, whatever named (objects <= "
            f"{located['max_occlusion']:g} occluded for recall)",
            "",
            "| frames | objects | found | recall | answers | on an object | precision "
            "| shape accuracy |",
            "|---" * 8 + "|",
        ]
        for name, g in [("all", located["all"]), *located["groups"].items()]:
            lines.append(
                f"| {name} ({g['frames']}) | {g['objects']} | {g['found']} | "
                f"{_fmt(g['recall'])} | {g['answers']} | {g['on_objects']} | "
                f"{_fmt(g['precision'])} | {_fmt(g['shape_accuracy'])} |"
            )
    if d["by_frame"]:
        lines += ["", "| frame | objects | known | TP | FP | recall | recall (known) |"]
        lines += ["|---" * 7 + "|"]
        for name, f in d["by_frame"].items():
            lines.append(
                f"| {name} | {f['objects']} | {f['known_objects']} | {f['true_positives']} | "
                f"{f['false_positives']} | {_fmt(f['recall'])} | "
                f"{_fmt(f['recall_in_vocabulary'])} |"
            )
    p = summary["pose"]
    low, high = p["range_m"]
    lines += ["", f"## Pose ({low}-{high} m, occlusion <= {p['max_occlusion']}; median / p90)", ""]
    lines += [
        "| noise | objects | failed | surface centroid (mm) | centre, raw (mm) "
        "| centre, shape fit (mm) | principal axis (deg) | fitted axis (deg) "
        "| box rotation (deg) |",
        "|---" * 9 + "|",
    ]
    for noise, g in p["by_noise"].items():
        cells = [
            f"{_fmt(g[k]['median'])} / {_fmt(g[k]['p90'])}"
            for k in (
                "surface_error_mm",
                "centre_error_mm",
                "shape_centre_error_mm",
                "principal_axis_error_deg",
                "fitted_axis_error_deg",
                "box_rotation_error_deg",
            )
        ]
        failed = sum(g["failures"].values())
        lines.append(f"| {noise} | {g['objects']} | {failed} | " + " | ".join(cells) + " |")
    g = summary["grasp"]
    lines += ["", "## Grasps (correct targets)", ""]
    lines += ["| checked | valid | point inside | width ok |", "|---|---|---|---|"]
    lines.append(
        f"| {g['checked']} | {_fmt(g['valid_rate'])} | {_fmt(g['inside_rate'])} | "
        f"{_fmt(g['width_ok_rate'])} |"
    )
    lines += ["", "## Latency (ms, excluding model loading)", "", "| what | n | median | p95 |"]
    lines += ["|---|---|---|---|"]
    for name, stats in summary["latency_ms"].items():
        if name != "stages_median":
            lines.append(
                f"| {name} | {stats['n']} | {_fmt(stats['median'])} | {_fmt(stats.get('p95'))} |"
            )
    if "checks" in summary:
        lines += ["", "## Threshold checks", "", "| metric | value | bound | passed | note |"]
        lines += ["|---|---|---|---|---|"]
        for c in summary["checks"]:
            bound = " ".join(f"{k} {c[k]}" for k in ("min", "max") if k in c)
            note = str(c.get("note", "")).replace("|", "/")
            lines.append(
                f"| {c['metric']} | {_fmt(c['value'])} | {bound} | {c['passed']} | {note} |"
            )
    return "\n".join(lines) + "\n"


def write_report(run: EvalRun, summary: Mapping[str, Any], folder: str | Path) -> list[Path]:
    """summary.json, summary.md, queries.jsonl, poses.jsonl and the PNG plots under ``folder``."""
    from .plots import write_plots

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = [folder / "summary.json", folder / "summary.md"]
    written[0].write_text(json.dumps(summary, indent=1))
    written[1].write_text(to_markdown(summary))
    rows = folder / "queries.jsonl"
    with rows.open("w") as out:
        for r in run.queries:
            row = {k: v for k, v in vars(r).items() if k != "grasp"}
            if r.grasp is not None:
                row["grasp"] = {**vars(r.grasp), "valid": r.grasp.valid}
            out.write(json.dumps(row, default=_jsonable) + "\n")
    poses = folder / "poses.jsonl"
    with poses.open("w") as out:
        for p in run.poses:
            out.write(json.dumps(vars(p), default=_jsonable) + "\n")
    return [*written, rows, poses, *write_plots(run, folder)]


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return dict(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
