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

from dataclasses import replace

from ..failures import SkillFailure
from ..perception.geometry import estimate_pose
from ..perception.query_parser import parse_query
from ..runtime import Perception
from ..timing import RunContext
from ..types import Frame, Pose6D
from ._detection import MAX_QUERY_CHARS, Detected, detect_noun, locate, validate_query
from ._misses import ambiguous_failure, is_tie, miss_failure, seen_evidence, sense_ambiguity
from .results import FindResult, FoundObject

__all__ = [
    "MAX_QUERY_CHARS",
    "Detected",
    "FindResult",
    "FoundObject",
    "detect_noun",
    "find_object",
    "validate_query",
]


def find_object(
    perception: Perception,
    frame: Frame,
    query: str,
    *,
    with_pose: bool = True,
    timings: RunContext | None = None,
) -> FindResult | SkillFailure:
    """Find ``query`` in ``frame``. With depth and intrinsics, the target gets a Pose6D."""
    if failure := validate_query(query):
        return failure
    query = query.strip()
    timings = timings or RunContext()
    parsed = parse_query(query)
    if (not parsed.is_plain or parsed.unparsed) and not _is_label(query, perception):
        from .ground_query import ground_query

        return ground_query(perception, frame, query, with_pose=with_pose, timings=timings)
    detected = detect_noun(perception, frame, parsed.noun, timings, position=parsed.position)
    if isinstance(detected, SkillFailure):
        return detected
    if len(detected.strong) == 0:
        return miss_failure(query, detected, perception.config)
    strong = detected.strong
    if failure := sense_ambiguity(query, detected):
        return failure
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


def _is_label(query: str, perception: Perception) -> bool:
    """A label that reads like an attribute ("red blob", "High heels") is still just a label."""
    vocabulary = perception.detector.vocabulary or ()
    words = [w for w in query.lower().split() if w not in ("the", "a", "an", "any")]
    return " ".join(words) in {label.lower() for label in vocabulary}


def with_pose_of(found: FoundObject, pose: Pose6D) -> FoundObject:
    return replace(found, pose=pose)
