"""FindObject: find an object by description; segment it; estimate its pose when depth is given.

    detect → keep what the query's words mean (text matcher) → threshold + NMS
    → choose the best → segment → pose (with depth)

Misses are results: NOT_FOUND when no detection means the query (with what
*was* seen and the words the detector knows), LOW_CONFIDENCE when the object
is there but below the threshold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..failures import FailureCode, SkillFailure
from ..perception.boxes import nms, select
from ..perception.geometry import estimate_pose
from ..perception.masks import box_masks, mask_area, mask_centroid
from ..runtime import Perception
from ..timing import Timings
from ..types import Detections, Frame, Pose6D, TextMatch

__all__ = ["FindResult", "FoundObject", "find_object", "validate_query"]

MAX_QUERY_CHARS = 300


@dataclass(frozen=True, eq=False)
class FoundObject:
    """One located object. bbox: pixel xyxy; mask: HxW bool (not serialised)."""

    bbox: tuple[float, float, float, float]
    score: float
    label: str
    query: str
    mask: np.ndarray
    mask_source: str  # the segmenter that produced the mask ("box" after a fallback)
    pose: Pose6D | None = None

    @property
    def mask_area(self) -> int:
        return mask_area(self.mask)

    @property
    def mask_centroid(self) -> tuple[float, float] | None:
        return mask_centroid(self.mask)


@dataclass(frozen=True, eq=False)
class FindResult:
    """The chosen target, the ranked candidates (target first) and how the query was read."""

    query: str
    target: FoundObject
    candidates: tuple[FoundObject, ...]
    label_matches: tuple[TextMatch, ...]
    seen: Detections  # everything above the evidence threshold, any label
    frame_id: str
    stamp: float
    pose_failure: SkillFailure | None = None  # why there is no pose although depth was given
    extras: dict[str, object] = field(default_factory=dict)


def validate_query(query: str) -> SkillFailure | None:
    if not isinstance(query, str) or not query.strip():
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            "the query is empty; say what to look for",
            hints=("pass a query such as 'coffee cup'",),
        )
    if len(query) > MAX_QUERY_CHARS:
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            f"the query has {len(query)} characters; at most {MAX_QUERY_CHARS} are accepted",
            hints=("describe the object in a few words",),
        )
    return None


def find_object(
    perception: Perception,
    frame: Frame,
    query: str,
    *,
    with_pose: bool = True,
    timings: Timings | None = None,
) -> FindResult | SkillFailure:
    """Find ``query`` in ``frame``. With depth and intrinsics, the target gets a Pose6D."""
    if failure := validate_query(query):
        return failure
    query = query.strip()
    timings = timings or Timings()
    config = perception.config
    detector = perception.detector
    with timings.stage("load"):
        detector.load()

    vocabulary = detector.vocabulary
    matches: tuple[TextMatch, ...] = ()
    if vocabulary is None:  # open vocabulary: the detector reads the query itself
        raw = detector.detect(frame.rgb, prompts=[query], timings=timings)
        wanted = set(raw.labels)
    else:
        raw = detector.detect(frame.rgb, timings=timings)
        with timings.stage("text_match"):
            perception.text_matcher.load()
            matches = perception.text_matcher.match(query, vocabulary)
        wanted = {m.label for m in matches}

    with timings.stage("select"):
        seen = select(
            raw,
            config.detection.evidence_threshold,
            config.detection.nms_iou,
            config.detection.max_detections,
        )
        if vocabulary is not None and not matches:
            return _no_label_failure(query, vocabulary, seen)
        relevant = seen[np.array([label in wanted for label in seen.labels], dtype=bool)]
        strong = relevant[relevant.scores >= config.detection.score_threshold]
        # one object may score as several matching labels (Mug and Coffee cup): keep the best
        strong = strong[nms(strong.xyxy, strong.scores, config.detection.nms_iou)]
    if len(strong) == 0:
        return _miss_failure(query, matches, relevant, seen, config)

    with timings.stage("segment"):
        masks, sources = _segment(perception, frame, strong.xyxy)
    candidates = [
        FoundObject(
            bbox=tuple(float(v) for v in strong.xyxy[i]),  # type: ignore[arg-type]
            score=float(strong.scores[i]),
            label=strong.labels[i],
            query=query,
            mask=masks[i],
            mask_source=sources[i],
        )
        for i in range(len(strong))
    ]
    target = candidates[0]
    pose_failure = None
    if with_pose and frame.depth is not None:
        with timings.stage("pose"):
            pose = estimate_pose(frame, target.mask, config.pose)
        if isinstance(pose, SkillFailure):
            pose_failure = pose
        else:
            target = _with_pose(target, pose)
            candidates[0] = target
    return FindResult(
        query, target, tuple(candidates), matches, seen, frame.frame_id, frame.stamp, pose_failure
    )


def _segment(
    perception: Perception, frame: Frame, xyxy: np.ndarray
) -> tuple[np.ndarray, list[str]]:
    """Masks from the configured segmenter; a mask too small for its box falls back."""
    segmenter = perception.segmenter
    segmenter.load()
    masks = segmenter.segment(frame, xyxy)
    name = perception.config.segmenter.backend
    sources = [name] * len(xyxy)
    settings = perception.config.segmentation
    box_areas = np.clip(xyxy[:, 2] - xyxy[:, 0], 0, None) * np.clip(
        xyxy[:, 3] - xyxy[:, 1], 0, None
    )
    weak = masks.reshape(len(xyxy), -1).sum(axis=1) < settings.min_mask_fraction * box_areas
    if weak.any():
        if settings.fallback == "box":
            fallback = box_masks(xyxy[weak], frame.height, frame.width)
        else:
            backup = perception.backend_named("segmenter", settings.fallback)
            backup.load()
            fallback = backup.segment(frame, xyxy[weak])
        masks = masks.copy()
        masks[weak] = fallback
        for i in np.flatnonzero(weak):
            sources[i] = settings.fallback
    return masks, sources


def _with_pose(found: FoundObject, pose: Pose6D) -> FoundObject:
    return FoundObject(
        found.bbox, found.score, found.label, found.query, found.mask, found.mask_source, pose
    )


def seen_evidence(seen: Detections, limit: int = 8) -> list[dict[str, object]]:
    """What the detector saw, for a failure's evidence (best first)."""
    return [
        {
            "label": seen.labels[i],
            "score": round(float(seen.scores[i]), 3),
            "bbox": [round(float(v), 1) for v in seen.xyxy[i]],
        }
        for i in range(min(len(seen), limit))
    ]


def _seen_summary(seen: Detections) -> str:
    if len(seen) == 0:
        return "nothing"
    return ", ".join(f"{seen.labels[i]} {seen.scores[i]:.2f}" for i in range(min(len(seen), 4)))


def _try_hints(seen: Detections, limit: int = 3) -> list[str]:
    labels = list(dict.fromkeys(seen.labels))[:limit]
    return [f"try query '{label.lower()}'" for label in labels]


def _no_label_failure(query: str, vocabulary: tuple[str, ...], seen: Detections) -> SkillFailure:
    return SkillFailure(
        FailureCode.NOT_FOUND,
        f"the detector has no label for '{query}'; saw: {_seen_summary(seen)}",
        evidence={"candidates": seen_evidence(seen), "vocabulary": list(vocabulary)},
        hints=(
            *_try_hints(seen),
            f"use one of the detector's labels: {', '.join(v.lower() for v in vocabulary)}",
            "select an open-vocabulary detector backend (e.g. grounding_dino_onnx)",
        ),
    )


def _miss_failure(
    query: str,
    matches: tuple[TextMatch, ...],
    relevant: Detections,
    seen: Detections,
    config: Config,
) -> SkillFailure:
    label_evidence = [
        {"label": m.label, "similarity": round(m.similarity, 3), "method": m.method}
        for m in matches
    ]
    if len(relevant):
        best = float(relevant.scores[0])
        relaxed = max(best - 0.05, 0.05)
        return SkillFailure(
            FailureCode.LOW_CONFIDENCE,
            f"'{query}' may be there ({relevant.labels[0]} {best:.2f}) but scores below "
            f"the threshold {config.detection.score_threshold:.2f}",
            evidence={
                "candidates": seen_evidence(relevant),
                "labels": label_evidence,
                "score_threshold": config.detection.score_threshold,
            },
            hints=(
                "move closer or improve the view of the object",
                f"relax the threshold: --set detection.score_threshold={relaxed:.2f}",
            ),
        )
    return SkillFailure(
        FailureCode.NOT_FOUND,
        f"no {query} in view; saw: {_seen_summary(seen)}",
        evidence={"candidates": seen_evidence(seen), "labels": label_evidence},
        hints=(*_try_hints(seen), "look elsewhere: turn the camera or move the robot"),
    )
