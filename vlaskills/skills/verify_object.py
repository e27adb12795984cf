"""VerifyWithCLIP: is the found object really what the description says?

A description passes only when every word of it was checked and held; a
verifier never passes a word it did not check. The words are split by the
query grammar, and each part goes to what can check it:

- the **category** (the noun: "mug", "cat") is checked by re-detecting on a
  crop around the object's box — the zoom pass's "look closer" crop (the box
  and its surroundings, at least ``MIN_CROP_PX`` so a small object is seen
  near the detector's own scale) — contrastively over a closed-set detector's
  labels: the best detection overlapping the object (IoU at least
  ``MIN_OVERLAP``) of a label the noun *means* (an exact, synonym or hyponym
  text match; a more general label or a merely similar wording does not
  confirm it) must reach ``detection.score_threshold`` (what finding it would
  take) and beat the best one of any other label by
  ``verification.min_margin``;
- **colours** ("red") go to the configured verifier, contrasted with every
  other palette colour ("red cup" against "orange cup", "blue cup", ...);
- other **attributes** ("ceramic") go to the configured verifier too, which
  may not know them: the built-in ``color`` verifier checks colours only;
  CLIP (``clip_onnx``) checks any description.

Selectors and relations ("largest", "on the left", "next to the laptop")
describe an object among others; finding resolves them, a check of one object
cannot. Words nothing configured can check make the answer
BACKEND_UNAVAILABLE naming them; a check that fails makes it
VERIFICATION_FAILED with every score as evidence.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..failures import FailureCode, InputError, SkillFailure, VlaskillsError
from ..hints import Hint
from ..perception.boxes import box_iou, select
from ..perception.colour_terms import COLOUR_WORDS
from ..perception.query_parser import ANY_OBJECT, ParsedQuery, parse_query
from ..perception.zoom import candidate_crops
from ..runtime import Perception
from ..types import Frame, TextMatch
from ._contrast import GRAMMAR_WORDS, Check, Verification, contrast_prompts, score_description
from ._pipeline import MAX_QUERY_CHARS, Query, read_query, text_problem
from .results import FoundObject

__all__ = [
    "CONFIRMING_METHODS",
    "MIN_OVERLAP",
    "Check",
    "Verification",
    "contrast_prompts",
    "object_description",
    "read_description",
    "score_description",
    "validate_description",
    "verify_object",
]

# A re-detection is of the object when its box has at least this IoU with the object's
# box. Measured on scikit-image's coffee, chelsea and astronaut photos and the
# Middlebury frame: re-detections of the same object overlap 0.85-1.0; neighbours and
# parts 0.1-0.3; a detector's guess on a 10x10 px crop covers the whole crop (0.58).
MIN_OVERLAP = 0.5
# Text-match methods that say a label *is* what the noun names. "hypernym" (a more
# general label) and "embedding" (similar wording: "motorcycle" ~ Bicycle 0.47) do not.
CONFIRMING_METHODS = frozenset({"exact", "synonym", "hyponym", "any"})
_GRAMMAR_WORDS = GRAMMAR_WORDS


def object_description(query: str) -> str:
    """The part of ``query`` one object can be checked against: "the red cup on the
    left" → "red cup" (the selector and relation are resolved by finding it)."""
    parsed = parse_query(query.strip())
    words = [*parsed.colours, parsed.noun]
    return query.strip() if parsed.implicit_noun else " ".join(words)


def verify_object(
    perception: Perception,
    frame: Frame,
    target: FoundObject,
    description: str | Query,
    alternatives: Sequence[str] | None = None,
) -> Verification | SkillFailure:
    """A passed Verification, VERIFICATION_FAILED with every score as evidence, or
    BACKEND_UNAVAILABLE naming the words nothing configured can check.

    ``alternatives`` replace the verifier's own contrast prompts (for the
    colour or attribute check; the category is always contrasted over the
    detector's labels).
    """
    try:
        read = description if isinstance(description, Query) else read_description(description)
        text, parsed = read.text, read.parsed
        box = _box_in_frame(target.bbox, frame)
        checks, missing = _run_checks(perception, frame, target, box, parsed, alternatives)
    except VlaskillsError as exc:
        return exc.to_failure({"target": _target_evidence(target)})
    unchecked = [phrase for _, phrase in missing]
    failed = [c for c in checks if not c.passed]
    if failed:
        return _failed(perception, text, target, checks, failed, unchecked)
    if missing:
        return _unavailable(perception, text, parsed, target, checks, missing)
    if not checks:  # "any object": nothing to check is not a confirmation
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            f"'{text}' says nothing to check about the object",
            hints=(
                Hint.fix_input(
                    "describe what the object should be, e.g. 'red cup'",
                    "description",
                ),
            ),
        )
    weakest = min(checks, key=lambda c: c.margin)
    return Verification(
        description=text,
        passed=True,
        probability=min(c.probability for c in checks),
        margin=weakest.margin,
        scores=tuple(s for c in checks for s in c.scores),
        verifier=" + ".join(dict.fromkeys(c.verifier for c in checks)),
        checks=tuple(checks),
    )


def _run_checks(
    perception: Perception,
    frame: Frame,
    target: FoundObject,
    box: tuple[float, float, float, float],
    parsed: ParsedQuery,
    alternatives: Sequence[str] | None,
) -> tuple[list[Check], list[tuple[str, str]]]:
    """Every check the description needs, run; and (kind, phrase) of what nothing could
    check, kind "selector", "attribute" or "noun"."""
    unchecked = [("selector", phrase) for phrase in _selectors(parsed)]
    checks: list[Check] = []
    noun = parsed.noun
    category_words, attributes = _split_noun(perception, noun)
    attributes += [w for w in parsed.unparsed if w not in _GRAMMAR_WORDS]
    if parsed.colours:
        phrase = " ".join([*parsed.colours, noun])
        checks.append(_verifier_check(perception, frame, target, phrase, alternatives, "colour"))
    if attributes:
        phrase = " ".join([*attributes, noun])
        try:
            checks.append(
                _verifier_check(perception, frame, target, phrase, alternatives, "attribute")
            )
        except VlaskillsError as exc:
            if exc.code is not FailureCode.BACKEND_UNAVAILABLE:
                raise
            unchecked.extend(("attribute", f"'{w}'") for w in attributes)
    elif alternatives and not parsed.colours:
        try:
            checks.append(
                _verifier_check(perception, frame, target, noun, alternatives, "alternatives")
            )
        except VlaskillsError as exc:
            if exc.code is not FailureCode.BACKEND_UNAVAILABLE:
                raise
            unchecked.append(("attribute", f"'{noun}' against the alternatives"))
    if category_words:
        category = _category_check(perception, frame, box, category_words)
        if isinstance(category, str):
            unchecked.append(("noun", category))
        else:
            checks.append(category)
    return checks, unchecked


def _selectors(parsed: ParsedQuery) -> list[str]:
    """The parts of the description about an object among others."""
    found = []
    if parsed.size:
        found.append(f"size '{parsed.size}'")
    if parsed.superlative:
        found.append(f"'{parsed.superlative}'")
    if parsed.ordinal is not None:
        found.append(f"ordinal {parsed.ordinal}")
    if parsed.position or parsed.ordinal_from:
        found.append(f"position '{parsed.position or parsed.ordinal_from}'")
    if parsed.relation is not None:
        ref = parsed.relation.reference or "the robot"
        found.append(f"relation '{parsed.relation.kind.replace('_', ' ')} {ref}'")
    return found


def _split_noun(perception: Perception, noun: str) -> tuple[str, list[str]]:
    """(the words re-detection checks, the words it does not) of the noun phrase.

    A word before the head noun is an attribute when the text matcher reads
    the phrase the same with and without it ("ceramic mug" is matched as
    "mug"); it is part of the category when it changes the match ("coffee
    cup", "water bottle") or is in a label the noun means.
    """
    words = noun.split()
    if not words or " ".join(words) in ANY_OBJECT:
        return "", []
    vocabulary = perception.detector.vocabulary
    if vocabulary is None or len(words) == 1:
        return noun, []
    matcher = perception.text_matcher
    matcher.load()

    def key(phrase: str) -> frozenset[tuple[str, str]]:
        return frozenset((m.label, m.method) for m in matcher.match(phrase, vocabulary))

    label_words = {
        w for m in _meaning(matcher.match(noun, vocabulary)) for w in m.label.lower().split()
    }
    attributes = []
    for i, word in enumerate(words[:-1]):
        if word in _GRAMMAR_WORDS or word in label_words:
            continue
        if key(" ".join(words[i:])) == key(" ".join(words[i + 1 :])):
            attributes.append(word)
    category = " ".join(w for w in words if w not in attributes)
    return category, attributes


def _meaning(matches: Sequence[TextMatch]) -> list[TextMatch]:
    return [m for m in matches if m.method in CONFIRMING_METHODS and not m.is_weak]


def _verifier_check(
    perception: Perception,
    frame: Frame,
    target: FoundObject,
    phrase: str,
    alternatives: Sequence[str] | None,
    what: str,
) -> Check:
    result = score_description(perception, frame, target, phrase, alternatives)
    words = " ".join(w for w in phrase.split() if w in COLOUR_WORDS) if what == "colour" else phrase
    alternative = result.best_alternative
    return Check(
        words=words,
        verifier=result.verifier,
        passed=result.passed,
        probability=result.probability,
        margin=result.margin,
        scores=result.scores,
        against="" if alternative is None else alternative[0],
    )


def _category_check(
    perception: Perception,
    frame: Frame,
    box: tuple[float, float, float, float],
    noun: str,
) -> Check | str:
    """Re-detect on the box's crop; a Check, or why ``noun`` cannot be checked this way."""
    detector = perception.detector
    detector.load()
    vocabulary = detector.vocabulary
    name = perception.config.detector.backend
    if vocabulary is None:
        return f"'{noun}' (the open-vocabulary detector {name} has no labels to contrast)"
    matcher = perception.text_matcher
    matcher.load()
    matches = matcher.match(noun, vocabulary)
    meant = {m.label for m in _meaning(matches)}
    if not meant:
        near = ", ".join(f"{m.label} ({m.method})" for m in matches)
        return f"'{noun}' (no label of {name} means it" + (f"; only {near}" if near else "") + ")"
    # the crop a second look would take: a tiny box is not upscaled into a blur
    (tile,) = candidate_crops(np.array([box], np.float32), frame.width, frame.height)
    cx1, cy1 = tile.x0, tile.y0
    crop = np.ascontiguousarray(frame.rgb[tile.y0 : tile.y1, tile.x0 : tile.x1])
    config = perception.config.detection
    raw = detector.detect(crop)
    seen = select(raw, config.evidence_threshold, config.nms_iou, config.max_detections)
    shifted = seen.xyxy.reshape(-1, 4) + np.array([cx1, cy1, cx1, cy1], dtype=np.float32)
    overlap = box_iou(shifted, np.array([box], dtype=np.float32))[:, 0]  # (N,)
    best: dict[str, float] = {}
    for label, score, iou in zip(seen.labels, seen.scores, overlap, strict=True):
        if iou >= MIN_OVERLAP:
            best[label] = max(best.get(label, 0.0), float(score))
    ranked = sorted(best.items(), key=lambda kv: -kv[1])
    mine = next(((label, s) for label, s in ranked if label in meant), ("", 0.0))
    other = next(((label, s) for label, s in ranked if label not in meant), ("", 0.0))
    margin = mine[1] - other[1]
    return Check(
        words=noun,
        verifier=f"{name} re-detection",
        passed=mine[1] >= config.score_threshold
        and margin >= perception.config.verification.min_margin,
        probability=mine[1],
        margin=margin,
        scores=tuple((f"{label} (re-detected)", round(s, 4)) for label, s in ranked[:5]),
        against=other[0],
    )


def validate_description(description: object) -> str:
    """The stripped description, or InputError (INVALID_INPUT) saying what is wrong."""
    return read_description(description).text


def read_description(description: object) -> Query:
    """The description, stripped and parsed once, or InputError (INVALID_INPUT).

    The pipeline's query checks (:func:`read_query`) on the stripped text, worded
    for a description.
    """
    text = description.strip() if isinstance(description, str) else description
    read = read_query(text)
    if isinstance(read, Query):
        return read
    problem = text_problem(text)
    if problem is None:  # the text passed: it is the parse that names no object
        raise _invalid(
            "the description names no object",
            hint="name what the object should be, e.g. 'red cup' or 'mug'",
        )
    if problem.kind == "empty":
        raise _invalid("the description to verify is empty", hint="pass one, e.g. 'red cup'")
    if problem.kind == "too_long":
        raise _invalid(
            f"the description has {problem.length} characters; at most {MAX_QUERY_CHARS} pass",
            hint="describe the object in a few words",
        )
    raise _invalid(
        "the description contains a control character", hint="pass plain words, e.g. 'mug'"
    )


def _box_in_frame(bbox: Sequence[float], frame: Frame) -> tuple[float, float, float, float]:
    """The object's box clipped to the image; INVALID_INPUT when nothing of it is inside."""
    x1, y1, x2, y2 = (float(v) for v in bbox)
    if not all(np.isfinite([x1, y1, x2, y2])):
        raise _invalid(f"box: expected finite pixel coordinates, got {_short(bbox)}")
    cx1, cy1 = max(x1, 0.0), max(y1, 0.0)
    cx2, cy2 = min(x2, float(frame.width)), min(y2, float(frame.height))
    if not (cx1 < cx2 and cy1 < cy2):
        raise _invalid(
            f"box {_short(bbox)} lies outside the {frame.width}x{frame.height} image",
            hint="pass a box in the image's pixels, x1 < x2 <= width, y1 < y2 <= height",
        )
    return cx1, cy1, cx2, cy2


def _short(bbox: Sequence[float]) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in list(bbox)[:4]) + "]"


def _invalid(message: str, hint: str = "") -> VlaskillsError:
    return InputError(message, hints=[Hint.fix_input(hint)] if hint else [])


def _target_evidence(target: FoundObject) -> dict[str, object]:
    return {
        "label": target.label,
        "score": round(target.score, 3),
        "bbox": [round(float(v), 1) for v in target.bbox],
    }


def _evidence(
    perception: Perception, target: FoundObject, checks: list[Check], unchecked: list[str]
) -> dict[str, object]:
    return {
        "scores": {p: s for c in checks for p, s in c.scores},
        "checks": [
            {
                "words": c.words,
                "verifier": c.verifier,
                "passed": c.passed,
                "probability": round(c.probability, 4),
                "margin": round(c.margin, 4),
                "against": c.against,
            }
            for c in checks
        ],
        "unchecked": list(unchecked),
        "margin": round(min((c.margin for c in checks), default=0.0), 4),
        "min_margin": perception.config.verification.min_margin,
        "verifier": " + ".join(dict.fromkeys(c.verifier for c in checks)),
        "target": _target_evidence(target),
    }


def _failed(
    perception: Perception,
    text: str,
    target: FoundObject,
    checks: list[Check],
    failed: list[Check],
    unchecked: list[str],
) -> SkillFailure:
    need = perception.config.verification.min_margin
    floor = perception.config.detection.score_threshold
    parts = []
    hints: list[Hint] = []
    for c in failed:
        other = c.probability - c.margin  # the best contrasting score
        against = f" against '{c.against}' {other:.2f}" if c.against else ""
        parts.append(f"'{c.words}' {c.probability:.2f}{against} ({c.verifier})")
        if c.against and len(failed) == 1 and not unchecked and c.words != c.against:
            if c.verifier.endswith("re-detection"):
                continue  # another label is another object: never hinted
            # the same object as it looks ("try query 'red cup'"), when nothing else failed
            hints.append(  # the object as it looks is not the object described: a substitute
                Hint.change_query(
                    c.against, f"it reads as {c.against}, not {c.words}", substitute=True
                )
            )
    return SkillFailure(
        FailureCode.VERIFICATION_FAILED,
        f"'{text}' not confirmed: {'; '.join(parts)} (needs a margin of {need:.2f}"
        + (
            f"; a re-detection needs {floor:.2f})"
            if any(c.verifier.endswith("re-detection") for c in failed)
            else ")"
        ),
        evidence=_evidence(perception, target, checks, unchecked),
        hints=(
            *hints,
            Hint.move_camera("better_view", "look from another angle or under better light"),
        ),
    )


def _unavailable(
    perception: Perception,
    text: str,
    parsed: ParsedQuery,
    target: FoundObject,
    checks: list[Check],
    missing: list[tuple[str, str]],
) -> SkillFailure:
    unchecked = [phrase for _, phrase in missing]
    kinds = {kind for kind, _ in missing}
    held = ", ".join(f"'{c.words}'" for c in checks)
    hints = []
    if "attribute" in kinds:
        hints.append(
            Hint.enable_backend(
                "verifier", "clip_onnx", "enable the clip_onnx verifier to check other attributes"
            )
        )
    if "noun" in kinds:
        hints.append(
            Hint.enable_backend(
                "verifier",
                "clip_onnx",
                f"no detector label means '{parsed.noun}': enable the clip_onnx verifier, "
                f"or select a detector with a label for it",
            )
        )
    if "selector" in kinds:
        hints.append(
            Hint.fix_input(
                "selectors and relations ('largest', 'left of the laptop') are resolved by "
                f"find_object / ground_query; verify '{object_description(text)}' instead",
                "description",
            )
        )
    return SkillFailure(
        FailureCode.BACKEND_UNAVAILABLE,
        f"'{text}' cannot be fully verified: no configured verifier checks "
        f"{', '.join(unchecked)}" + (f" ({held} held)" if held else ""),
        evidence=_evidence(perception, target, checks, unchecked),
        hints=tuple(hints),
    )
