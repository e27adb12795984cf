"""GroundQuery: attributes, spatial relations and selectors pick one object among candidates.

    parse → detect the noun → segment (+ pose with depth) every candidate
    → colour → relation to a reference object → superlative / position /
    ordinal → one target, or AMBIGUOUS with the candidates that remain

Each applied constraint is recorded as a step ("colour red: kept 1 of 2"),
and each one that cannot be applied (a reference the detector has no label
for, words the grammar could not place) is reported in ``unevaluated`` rather
than silently dropped.
"""

from __future__ import annotations

from ..failures import FailureCode, SkillFailure, VlaskillsError
from ..perception.colour_terms import colour_words
from ..perception.query_parser import ParsedQuery, parse_query
from ..perception.relations import apply_relation, pick_ordinal, pick_position, rank_superlative
from ..runtime import Perception
from ..timing import RunContext
from ..types import Frame
from ._detection import detect_noun, locate, validate_query
from ._misses import ambiguous_failure, is_tie, miss_failure
from .results import FindResult, FoundObject, Grounding
from .verify_object import score_description

__all__ = ["ground_query"]


def ground_query(
    perception: Perception,
    frame: Frame,
    query: str,
    *,
    with_pose: bool = True,
    timings: RunContext | None = None,
) -> FindResult | SkillFailure:
    """Resolve ``query`` to one object; the result's ``grounding`` says how."""
    if failure := validate_query(query):
        return failure
    timings = timings or RunContext()
    parsed = parse_query(query.strip())
    detected = detect_noun(perception, frame, parsed.noun, timings, position=parsed.position)
    if isinstance(detected, SkillFailure):
        return detected
    if len(detected.strong) == 0:
        return miss_failure(parsed.noun, detected, perception.config)
    candidates, _ = locate(perception, frame, detected.strong, query, timings, with_pose)
    steps: list[str] = []
    unevaluated = [f"'{' '.join(parsed.unparsed)}': not understood"] if parsed.unparsed else []
    image_size = (frame.width, frame.height)

    if parsed.colours:
        coloured = _filter_colour(perception, frame, parsed, candidates, steps)
        if isinstance(coloured, SkillFailure):
            return coloured
        candidates = coloured

    if parsed.relation is not None:
        relation = parsed.relation
        relation_words = relation.kind.replace("_", " ")
        references = None
        if relation.reference is not None:
            ref = detect_noun(perception, frame, relation.reference, timings, raw=detected.raw)
            if isinstance(ref, SkillFailure):  # no label for the reference: say so, go on
                unevaluated.append(f"{relation.kind} {relation.reference}: {ref.message}")
            elif len(ref.strong) == 0:
                return _failure(
                    FailureCode.NOT_FOUND,
                    f"no {relation.reference} to find the {parsed.noun} {relation_words}",
                    candidates,
                    hints=(f"try query '{parsed.noun}' without the relation",),
                )
            else:
                references, _ = locate(
                    perception, frame, ref.strong, relation.reference, timings, with_pose
                )
        if references is not None:
            order = apply_relation(
                [c.placed() for c in candidates],
                relation.kind,
                [r.placed() for r in references],
                image_size,
            )
            if not order:
                return _failure(
                    FailureCode.NOT_FOUND,
                    f"no {parsed.noun} is {relation_words} the {relation.reference}",
                    candidates + references,
                    hints=(f"try query '{parsed.noun}'",),
                )
            steps.append(
                f"{relation.kind} {relation.reference}: kept {len(order)} of "
                f"{len(candidates)}, nearest to it first"
            )
            candidates = [candidates[i] for i in order]

    selector = _selector(parsed)
    if selector is not None and len(candidates) > 0:
        placed = [c.placed() for c in candidates]
        kind, value = selector
        if kind == "ordinal":
            index = pick_ordinal(placed, parsed.ordinal or 1, parsed.ordinal_from)
            if index is None:
                return _failure(
                    FailureCode.NOT_FOUND,
                    f"asked for {parsed.noun} number {parsed.ordinal} but only "
                    f"{len(candidates)} are in view",
                    candidates,
                    hints=("move back to see more of the scene",),
                )
            order = [index] + [i for i in range(len(candidates)) if i != index]
        elif kind == "position":
            order = pick_position(placed, value, image_size)
        else:
            order = rank_superlative(placed, value)
        space = "3D" if all(p.position is not None for p in placed) else "2D"
        steps.append(f"{kind} {value}: chose 1 of {len(candidates)} ({space})")
        candidates = [candidates[i] for i in order]
    elif parsed.quantifier == "the" and is_tie([c.score for c in candidates], perception.config):
        return ambiguous_failure(query, parsed.noun, [c.evidence() for c in candidates])

    target = candidates[0]
    pose_failure = None
    if with_pose and frame.depth is not None and target.pose is None:
        from ..perception.geometry import estimate_pose

        pose = estimate_pose(frame, target.mask, perception.config.pose)
        pose_failure = pose if isinstance(pose, SkillFailure) else None
    return FindResult(
        query,
        target,
        tuple(candidates),
        detected.matches,
        detected.seen,
        frame.frame_id,
        frame.stamp,
        pose_failure,
        Grounding(parsed, tuple(steps), tuple(unevaluated)),
    )


def _selector(parsed: ParsedQuery) -> tuple[str, str] | None:
    if parsed.ordinal is not None:
        return "ordinal", str(parsed.ordinal)
    if parsed.superlative is not None:
        return "superlative", parsed.superlative
    if parsed.size is not None:  # "the big box" among boxes: the largest
        return "superlative", "largest" if parsed.size == "large" else "smallest"
    if parsed.position is not None:
        return "position", parsed.position
    return None


def _filter_colour(
    perception: Perception,
    frame: Frame,
    parsed: ParsedQuery,
    candidates: list[FoundObject],
    steps: list[str],
) -> list[FoundObject] | SkillFailure:
    description = f"{' '.join(parsed.colours)} {parsed.noun}"
    kept, seen = [], []
    for candidate in candidates:
        try:
            verdict = score_description(perception, frame, candidate, description)
        except VlaskillsError as exc:
            return exc.to_failure({"candidates": [c.evidence() for c in candidates]})
        (best, p1), (_, p2) = verdict.scores[0], verdict.scores[1]
        # name a colour only when it wins clearly: a hint must lead to a query that passes
        clear = p1 - p2 >= perception.config.verification.min_margin
        colour = next(iter(colour_words(best)), "") if clear else ""
        seen.append(
            {
                **candidate.evidence(),
                "colour": colour or "unclear",
                "scores": dict(verdict.scores[:3]),
            }
        )
        if verdict.passed:
            kept.append(candidate)
    steps.append(f"colour {' '.join(parsed.colours)}: kept {len(kept)} of {len(candidates)}")
    if kept:
        return kept
    names = ", ".join(_seen_name(s) for s in seen)
    hints = [f"try query '{s['colour']} {parsed.noun}'" for s in seen if s["colour"] != "unclear"]
    hints.append(f"try query '{parsed.noun}' without the colour")
    return SkillFailure(
        FailureCode.NOT_FOUND,
        f"no {description} in view; saw: {names}",
        evidence={"candidates": seen},
        hints=tuple(dict.fromkeys(hints)),
    )


def _seen_name(seen: dict[str, object]) -> str:
    colour = "" if seen["colour"] == "unclear" else f"{seen['colour']} "
    return f"{colour}{seen['label']} {seen['score']:.2f}".lower()


def _failure(
    code: FailureCode, message: str, candidates: list[FoundObject], hints: tuple[str, ...]
) -> SkillFailure:
    return SkillFailure(code, message, {"candidates": [c.evidence() for c in candidates]}, hints)
