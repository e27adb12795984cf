"""A miss the depth detector can answer: "the box" where the colour detectors know no box.

Private to the skills. When a noun finds nothing (NOT_FOUND) on a frame with depth and
intrinsics, and the configured detector does not already use depth, the ``depth_objects``
detector (:mod:`vlaskills.perception_plugins.depth_objects`) is run on the same frame
with the same text matcher: if it has strong candidates the noun means ("box" → box,
"thing" → object), the miss gets a recovery hint to retry with it and the candidates as
evidence (``depth_candidates``). Solids of a shape more general than the noun ("can",
"bottle" → cylinder; "ball" → sphere) get the same retry, worded as candidates to
confirm: the depth detector never answers such a noun itself (it answers NOT_FOUND with
them as ``weak_candidates`` and a ``verify_candidate`` hint). Without depth shaped like
the noun nothing changes: a planner is never sent to the depth detector to see what is
not there. A noun that no shape names, not even a more general one ("bin", "door",
"helmet"), costs no depth pass at all (≈ 140 ms on the native Middlebury frame).

Not for a query that ranks ("the box on the left", "the farthest box", "the second
box", "the large box"): the depth detector does not see every box (Middlebury: not the
two small ones left of the motorcycle's mirror), and a ranking among the ones it sees
ends on another box than the one meant. A plain noun, a colour or a relation ("the box
on the bottom shelf") is answered by any candidate that has it.
The depth pass is kept per frame (:attr:`Perception.frame_cache`), so the retry reuses it.
"""

from __future__ import annotations

import logging
from dataclasses import replace

from ..backends import Role
from ..config import override_config
from ..failures import BackendError, FailureCode, InputError, SkillFailure
from ..hints import Hint
from ..perception.query_parser import ParsedQuery
from ..runtime import Perception
from ..timing import RunContext
from ..types import Frame
from ._misses import seen_evidence

__all__ = ["DEPTH_DETECTOR", "with_depth_hint"]

log = logging.getLogger(__name__)

DEPTH_DETECTOR = "depth_objects"


def with_depth_hint(
    failure: SkillFailure,
    perception: Perception,
    frame: Frame,
    parsed: ParsedQuery,
    context: RunContext,
) -> SkillFailure:
    """``failure`` (a miss of ``parsed.noun``), with a retry on the depth detector first
    when that detector has strong candidates the noun means; else ``failure`` unchanged."""
    if failure.code is not FailureCode.NOT_FOUND or frame.depth is None or _ranks(parsed):
        return failure
    noun = parsed.noun
    if frame.intrinsics is None or _uses_depth_detector(perception):
        return failure
    from ._pipeline import detect_noun, label_matches  # the pipeline imports our callers

    setting = f"detector.backend={DEPTH_DETECTOR}"
    depth = perception.derive(override_config(perception.config, [setting]))
    vocabulary = depth.detector.vocabulary
    if vocabulary is not None and not label_matches(depth, noun, vocabulary)[0]:
        return failure  # no shape names the noun, not even a more general one: no depth pass
    try:
        detected = detect_noun(depth, frame, noun, context.fork(), position=None)
    except (InputError, BackendError) as exc:  # the depth it cannot use: the miss stands
        log.debug("no depth hint for %r: %s", noun, exc)
        return failure
    if isinstance(detected, SkillFailure):
        return _with_general_hint(failure, detected, noun)
    if len(detected.strong) == 0:
        return failure
    strong = detected.strong
    shapes = sorted(set(strong.labels))
    count = f"{len(strong)} solid{'s' if len(strong) > 1 else ''}"
    hint = Hint.retry_with(
        {"detector.backend": DEPTH_DETECTOR},
        f"the depth image shows {count} that '{noun}' names ({', '.join(shapes)}, best fit "
        f"{float(strong.scores[0]):.2f}): retry with the depth detector",
    )
    evidence = {**failure.evidence, "depth_candidates": seen_evidence(strong)}
    return replace(failure, evidence=evidence, hints=(hint, *failure.hints))


def _with_general_hint(failure: SkillFailure, depth_miss: SkillFailure, noun: str) -> SkillFailure:
    """``failure`` with a retry on the depth detector when that detector sees solids of a
    shape more general than the noun ("can" → cylinders): candidates to confirm, never an
    answer; else ``failure`` unchanged."""
    general = depth_miss.evidence.get("weak_candidates")
    if not isinstance(general, list) or not general:
        return failure
    shapes = sorted({str(c["label"]) for c in general})
    count = f"{len(general)} {' or '.join(shapes)}{'s' if len(general) > 1 else ''}"
    hint = Hint.retry_with(
        {"detector.backend": DEPTH_DETECTOR},
        f"the depth image shows {count}, more general than '{noun}': retry with the depth "
        f"detector for them as candidates, and confirm that one is '{noun}' before using it",
    )
    evidence = {**failure.evidence, "depth_candidates": general}
    return replace(failure, evidence=evidence, hints=(hint, *failure.hints))


def _ranks(parsed: ParsedQuery) -> bool:
    """Whether the query picks one object by comparing it with the others of its kind."""
    return bool(parsed.size or parsed.superlative or parsed.ordinal or parsed.position)


def _uses_depth_detector(perception: Perception) -> bool:
    """Whether the configured detector is the depth detector or fuses it."""
    if perception.config.detector.backend == DEPTH_DETECTOR:
        return True
    members = getattr(perception.backend(Role.DETECTOR), "members", ())
    return any(name == DEPTH_DETECTOR for name, _ in members)
