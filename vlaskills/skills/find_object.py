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

from ..failures import SkillFailure
from ..runtime import Perception
from ..timing import RunContext
from ..types import Frame
from ._depth_hint import with_depth_hint
from ._grounding import ground
from ._misses import ambiguous_failure, is_tie, miss_failure, seen_evidence, sense_ambiguity
from ._pipeline import (
    MAX_QUERY_CHARS,
    Detected,
    Query,
    detect_noun,
    locate,
    place,
    read_query,
    validate_query,
)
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
    context: RunContext | None = None,
) -> FindResult | SkillFailure:
    """Find ``query`` in ``frame``. With depth and intrinsics, the target gets a Pose6D
    (or, in ``pose_failure``, the reason it has none)."""
    read = read_query(query)
    if isinstance(read, SkillFailure):
        return read
    context = context or RunContext()
    if not read.is_plain and not _is_label(read.text, perception):
        return ground(perception, frame, read, with_pose, context)
    return _find(perception, frame, read, with_pose, context)


def _find(
    perception: Perception, frame: Frame, query: Query, with_pose: bool, context: RunContext
) -> FindResult | SkillFailure:
    parsed = query.parsed
    detected = detect_noun(perception, frame, parsed.noun, context, position=parsed.position)
    if isinstance(detected, SkillFailure):
        return with_depth_hint(detected, perception, frame, parsed, context)
    if len(detected.strong) == 0:
        miss = miss_failure(query.text, detected, perception.config)
        return with_depth_hint(miss, perception, frame, parsed, context)
    strong = detected.strong
    if failure := sense_ambiguity(query.text, detected):
        return failure
    if parsed.quantifier == "the" and is_tie(strong.scores, perception.config):
        return ambiguous_failure(query.text, parsed.noun, seen_evidence(strong))
    # only the target gets a pose: candidates are alternatives, not destinations
    segment = perception.config.segmentation.candidates
    candidates = locate(perception, frame, strong, query.text, context, False, segment)
    if with_pose:
        candidates[0] = place(perception, frame, candidates[0], context)
    return FindResult.chosen(query.text, candidates, detected.matches, detected.seen, frame)


def _is_label(query: str, perception: Perception) -> bool:
    """A label that reads like an attribute ("red blob", "High heels") is still just a label."""
    vocabulary = perception.detector.vocabulary or ()
    words = [w for w in query.lower().split() if w not in ("the", "a", "an", "any")]
    return " ".join(words) in {label.lower() for label in vocabulary}
