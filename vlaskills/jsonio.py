"""The JSON edge: typed results → the DESIGN.md JSON shapes (and nowhere else dicts)."""

from __future__ import annotations

from typing import Any

from .failures import SkillFailure
from .skills.find_object import FindResult, FoundObject
from .types import Pose6D, TextMatch

__all__ = ["envelope", "found_to_json", "pose_to_json"]


def _r(value: float, digits: int = 4) -> float:
    return round(float(value), digits)


def pose_to_json(pose: Pose6D) -> dict[str, Any]:
    return {
        "position": [_r(v) for v in pose.position],
        "orientation": [_r(v, 5) for v in pose.orientation],
        "frame_id": pose.frame_id,
        "extents": [_r(v) for v in pose.extents],
        "valid_depth_fraction": _r(pose.valid_depth_fraction, 3),
        "points_used": pose.points_used,
        "residual": _r(pose.residual, 5),
        **{key: _r(value) for key, value in pose.quality.items()},
    }


def found_to_json(found: FoundObject) -> dict[str, Any]:
    centroid = found.mask_centroid
    out: dict[str, Any] = {
        "bbox": [_r(v, 1) for v in found.bbox],
        "score": _r(found.score, 3),
        "label": found.label,
        "query": found.query,
        "mask_area": found.mask_area,
        "mask_centroid": None if centroid is None else [_r(v, 1) for v in centroid],
        "mask_source": found.mask_source,
    }
    if found.pose is not None:
        out["pose"] = pose_to_json(found.pose)
    return out


def _match_to_json(match: TextMatch) -> dict[str, Any]:
    return {"label": match.label, "similarity": _r(match.similarity, 3), "method": match.method}


def find_result_to_json(result: FindResult) -> dict[str, Any]:
    out: dict[str, Any] = {
        "query": result.query,
        "target": found_to_json(result.target),
        "candidates": [found_to_json(c) for c in result.candidates],
        "label_matches": [_match_to_json(m) for m in result.label_matches],
        "frame": {"frame_id": result.frame_id, "stamp": result.stamp},
    }
    if result.pose_failure is not None:
        out["pose_failure"] = result.pose_failure.to_json()
    return out


def envelope(
    skill: str, outcome: FindResult | SkillFailure, timing_ms: dict[str, float] | None = None
) -> dict[str, Any]:
    """``{"ok": true, "skill", "result", "timing_ms"}`` or ``{"ok": false, "skill", "failure"}``."""
    if isinstance(outcome, SkillFailure):
        out: dict[str, Any] = {"ok": False, "skill": skill, "failure": outcome.to_json()}
    else:
        out = {"ok": True, "skill": skill, "result": find_result_to_json(outcome)}
    if timing_ms is not None:
        out["timing_ms"] = timing_ms
    return out
