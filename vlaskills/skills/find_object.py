"""FindObject: find an object by description; segment it; estimate its pose when depth is given.

    detect → keep what the query's words mean (text matcher) → threshold + NMS
    → choose the best → segment → pose (with depth)

Queries with attributes or relations ("the red cup left of the bottle") are
handed to GroundQuery, which filters and selects among the same candidates.
Misses are results: NOT_FOUND when no detection means the query (with what
*was* seen and the words the detector knows), LOW_CONFIDENCE when the object
is there but below the threshold.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..config import Config
from ..failures import FailureCode, SkillFailure
from ..perception.boxes import nms, select
from ..perception.geometry import estimate_pose
from ..perception.masks import box_masks
from ..perception.query_parser import parse_query
from ..runtime import Perception
from ..timing import Timings
from ..types import Detections, Frame, Pose6D, TextMatch
from .results import FindResult, FoundObject

__all__ = ["Detected", "FindResult", "FoundObject", "detect_noun", "find_object", "validate_query"]

MAX_QUERY_CHARS = 300


def validate_query(query: str) -> SkillFailure | None:
    """INVALID_INPUT for a query no skill can act on, else None.

    Refused: a non-string or empty query, more than ``MAX_QUERY_CHARS``
    characters, a control character (a NUL is refused, never truncated at), and
    a query that names no object ("the", "the red one", punctuation): it must
    not be read as "any object". "any object" / "the largest object" name one.
    """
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
    # C0/C1 control characters and DEL; tab, newline and carriage return read as spaces
    control = next(
        (c for c in query if (c < " " and c not in "\t\n\r") or "\x7f" <= c < "\xa0"), None
    )
    if control is not None:
        name = "a NUL" if control == "\0" else f"the control character U+{ord(control):04X}"
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            f"the query contains {name} at position {query.index(control)}; "
            "a query is plain words",
            hints=("pass the object's name without control characters, e.g. 'coffee cup'",),
        )
    if parse_query(query).implicit_noun:
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            "the query names no object; say what to look for",
            evidence={"query": query if len(query) <= 80 else query[:77] + "..."},
            hints=(
                "name the object, e.g. 'the red cup'; say 'any object' for whatever is there",
            ),
        )
    return None


@dataclass(frozen=True, eq=False)
class Detected:
    """What one detector pass holds for a noun phrase."""

    noun: str
    raw: Detections  # every candidate the detector returned (reused for reference nouns)
    seen: Detections  # any label, above the evidence threshold, after NMS
    matches: tuple[TextMatch, ...]  # the labels the noun may mean
    relevant: Detections  # matching labels above the evidence threshold
    strong: Detections  # matching labels above the score threshold, one box per object


def detect_noun(
    perception: Perception,
    frame: Frame,
    noun: str,
    timings: Timings,
    raw: Detections | None = None,
) -> Detected | SkillFailure:
    """Detect (or reuse ``raw``) and keep the detections whose label ``noun`` means.

    ``noun`` "object" means any label. Returns NOT_FOUND when no label of a
    closed-set detector means the noun.
    """
    config = perception.config.detection
    detector = perception.detector
    with timings.stage("load"):
        detector.load()
    vocabulary = detector.vocabulary
    matches: tuple[TextMatch, ...] = ()
    if vocabulary is None:  # open vocabulary: the detector reads the noun itself
        raw = detector.detect(frame.rgb, prompts=[noun], timings=timings)
        wanted = set(raw.labels)
    else:
        if raw is None:
            raw = detector.detect(frame.rgb, timings=timings)
        with timings.stage("text_match"):
            if noun == "object":
                matches = tuple(TextMatch(noun, v, 1.0, "any") for v in vocabulary)
            else:
                perception.text_matcher.load()
                matches = perception.text_matcher.match(noun, vocabulary)
        wanted = {m.label for m in matches}
    with timings.stage("select"):
        seen = select(raw, config.evidence_threshold, config.nms_iou, config.max_detections)
        if vocabulary is not None and not matches:
            return _no_label_failure(noun, vocabulary, seen)
        relevant = seen[np.array([label in wanted for label in seen.labels], dtype=bool)]
        strong = relevant[relevant.scores >= config.score_threshold]
        # one object may score as several matching labels (Mug and Coffee cup): keep the best
        strong = strong[nms(strong.xyxy, strong.scores, config.nms_iou)]
    return Detected(noun, raw, seen, matches, relevant, strong)


def locate(
    perception: Perception,
    frame: Frame,
    detections: Detections,
    query: str,
    timings: Timings,
    with_pose: bool,
) -> tuple[list[FoundObject], dict[int, SkillFailure]]:
    """Segment every detection; with depth, give each a pose (failures by index)."""
    with timings.stage("segment"):
        masks, sources = _segment(perception, frame, detections.xyxy)
    found = []
    failures: dict[int, SkillFailure] = {}
    for i in range(len(detections)):
        pose = None
        if with_pose and frame.depth is not None:
            with timings.stage("pose"):
                outcome = estimate_pose(frame, masks[i], perception.config.pose)
            if isinstance(outcome, Pose6D):
                pose = outcome
            else:
                failures[i] = outcome
        found.append(
            FoundObject(
                bbox=tuple(float(v) for v in detections.xyxy[i]),  # type: ignore[arg-type]
                score=float(detections.scores[i]),
                label=detections.labels[i],
                query=query,
                mask=masks[i],
                mask_source=sources[i],
                pose=pose,
            )
        )
    return found, failures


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
    parsed = parse_query(query)
    if (not parsed.is_plain or parsed.unparsed) and not _is_label(query, perception):
        from .ground_query import ground_query

        return ground_query(perception, frame, query, with_pose=with_pose, timings=timings)
    detected = detect_noun(perception, frame, parsed.noun, timings)
    if isinstance(detected, SkillFailure):
        return detected
    if len(detected.strong) == 0:
        return miss_failure(query, detected, perception.config)
    strong = detected.strong
    if parsed.quantifier == "the" and is_tie(strong.scores, perception.config):
        return ambiguous_failure(query, parsed.noun, seen_evidence(strong))
    # only the target gets a pose: candidates are alternatives, not destinations
    candidates, _ = locate(perception, frame, detected.strong, query, timings, with_pose=False)
    target = candidates[0]
    pose_failure = None
    if with_pose and frame.depth is not None:
        with timings.stage("pose"):
            pose = estimate_pose(frame, target.mask, perception.config.pose)
        if isinstance(pose, SkillFailure):
            pose_failure = pose
        else:
            target = with_pose_of(target, pose)
            candidates[0] = target
    return FindResult(
        query,
        target,
        tuple(candidates),
        detected.matches,
        detected.seen,
        frame.frame_id,
        frame.stamp,
        pose_failure,
    )


def is_tie(scores: np.ndarray | list[float], config: Config) -> bool:
    """Two or more candidates whose best two scores are within the ambiguity margin."""
    return len(scores) > 1 and scores[0] - scores[1] < config.grounding.ambiguity_margin


def ambiguous_failure(query: str, noun: str, candidates: list[dict[str, object]]) -> SkillFailure:
    """AMBIGUOUS: "the X" but several X match about equally well."""
    return SkillFailure(
        FailureCode.AMBIGUOUS,
        f"{len(candidates)} objects match '{query}'; say which one",
        {"candidates": candidates},
        (
            f"try query 'the {noun} on the left'",
            f"try query 'the nearest {noun}'",
            f"try query 'any {noun}'",
        ),
    )


def _is_label(query: str, perception: Perception) -> bool:
    """A label that reads like an attribute ("red blob", "High heels") is still just a label."""
    vocabulary = perception.detector.vocabulary or ()
    words = [w for w in query.lower().split() if w not in ("the", "a", "an", "any")]
    return " ".join(words) in {label.lower() for label in vocabulary}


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
    areas = np.count_nonzero(masks.reshape(len(xyxy), -1), axis=1)
    weak = areas < settings.min_mask_fraction * box_areas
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


def with_pose_of(found: FoundObject, pose: Pose6D) -> FoundObject:
    return replace(found, pose=pose)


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


def miss_failure(query: str, detected: Detected, config: Config) -> SkillFailure:
    """NOT_FOUND or LOW_CONFIDENCE for a noun with no strong detection."""
    matches, relevant, seen = detected.matches, detected.relevant, detected.seen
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
