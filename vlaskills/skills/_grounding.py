"""Grounding: attributes, spatial relations and selectors pick one object among candidates.

    detect the noun → segment (+ pose with depth) every candidate
    → colour → relation to a reference object → superlative / position /
    ordinal → one target, or AMBIGUOUS with the candidates that remain

Each applied constraint is recorded as a step ("colour red: kept 1 of 2"),
and each one that cannot be applied (a reference the detector has no label
for, words the grammar could not place) is reported in ``unevaluated`` rather
than silently dropped. Private to the skills: ground_query runs it, and
find_object hands it the queries with more than a noun.
"""

from __future__ import annotations

from ..failures import FailureCode, SkillFailure, VlaskillsError
from ..hints import Hint
from ..perception.colour_terms import colour_words
from ..perception.query_parser import ParsedQuery, support_reference
from ..perception.relations import apply_relation, pick_ordinal, pick_position, rank_superlative
from ..runtime import Perception
from ..timing import RunContext
from ..types import Frame
from ._contrast import score_description
from ._depth_hint import with_depth_hint
from ._misses import ambiguous_failure, is_tie, miss_failure
from ._pipeline import Query, detect_noun, locate
from ._resting import on_support
from .results import FindResult, FoundObject, Grounding

__all__ = ["ground"]


def ground(
    perception: Perception, frame: Frame, query: Query, with_pose: bool, context: RunContext
) -> FindResult | SkillFailure:
    """Resolve ``query`` to one object; the result's ``grounding`` says how."""
    parsed = query.parsed
    detected = detect_noun(perception, frame, parsed.noun, context, position=parsed.position)
    if isinstance(detected, SkillFailure):
        return with_depth_hint(detected, perception, frame, parsed, context)
    if len(detected.strong) == 0:
        miss = miss_failure(
            parsed.noun, detected, perception.config, " ".join([*parsed.colours, parsed.noun])
        )
        return with_depth_hint(miss, perception, frame, parsed, context)
    candidates = locate(perception, frame, detected.strong, query.text, context, with_pose)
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
        support = (
            support_reference(relation.reference)
            if relation.reference is not None and relation.kind in ("on", "in")
            else None
        )
        resting: list[FoundObject] | None = None
        if support is not None and frame.depth is not None and frame.intrinsics is not None:
            # "on the bottom shelf": the surfaces the candidates rest on, from depth
            on = on_support(frame, candidates, parsed.noun, support, steps)
            if isinstance(on, SkillFailure):
                return on
            resting = on
        if resting is not None:
            candidates = resting
        elif relation.reference is not None:
            ref = detect_noun(perception, frame, relation.reference, context, raw=detected.raw)
            if isinstance(ref, SkillFailure):  # no label for the reference: say so, go on
                unevaluated.append(f"{relation.kind} {relation.reference}: {ref.message}")
            elif len(ref.strong) == 0:
                return _failure(
                    FailureCode.NOT_FOUND,
                    f"no {relation.reference} to find the {parsed.noun} {relation_words}",
                    candidates,
                    hints=(
                        Hint.change_query(
                            parsed.noun,
                            f"{_indefinite(parsed.noun)} is in view but no "
                            f"{relation.reference}: "
                            f"drop the relation only if any {parsed.noun} will do",
                            substitute=True,
                        ),
                    ),
                )
            else:
                references = locate(
                    perception, frame, ref.strong, relation.reference, context, with_pose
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
                    hints=(
                        Hint.change_query(
                            parsed.noun,
                            f"no {parsed.noun} is {relation_words} the {relation.reference}: "
                            f"drop the relation only if another {parsed.noun} will do",
                            substitute=True,
                        ),
                    ),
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
                    hints=(Hint.move_camera("back", "move back to see more of the scene"),),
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
        return ambiguous_failure(query.text, parsed.noun, [c.evidence() for c in candidates])

    grounding = Grounding(parsed, tuple(steps), tuple(unevaluated))
    return FindResult.chosen(
        query.text, candidates, detected.matches, detected.seen, frame, grounding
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
    # the same object in the colour it reads as is not the object asked for: substitutes
    hints = [
        Hint.change_query(
            f"{s['colour']} {parsed.noun}",
            f"a {s['colour']} {parsed.noun} is in view, not {description}",
            substitute=True,
        )
        for s in seen
        if s["colour"] != "unclear"
    ]
    hints.append(
        Hint.change_query(
            parsed.noun,
            f"drop the colour only if a {parsed.noun} of another colour will do",
            substitute=True,
        )
    )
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
    code: FailureCode, message: str, candidates: list[FoundObject], hints: tuple[Hint, ...]
) -> SkillFailure:
    return SkillFailure(code, message, {"candidates": [c.evidence() for c in candidates]}, hints)


def _indefinite(noun: str) -> str:
    """The noun with its article, by its first letter: "an object", "a box" (the sound is
    not known: "an hour" and "a unit" come out wrong, which a planner reads past)."""
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"
