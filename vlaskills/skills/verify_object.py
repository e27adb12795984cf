"""VerifyWithCLIP: is the found object really what the description says?

Verification is contrastive: the description is scored against alternatives
(other colours, or other nouns) by the configured verifier and must win by
``verification.min_margin``. With CLIP (``clip_onnx``) any description can be
checked; the built-in ``color`` verifier checks colour words only and answers
BACKEND_UNAVAILABLE for anything else, with a hint to enable CLIP.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..failures import FailureCode, SkillFailure, VlaskillsError
from ..perception.colour_terms import BASIC_COLOURS, COLOUR_WORDS, colour_words
from ..runtime import Perception
from ..types import Frame
from .find_object import FoundObject

__all__ = ["Verification", "contrast_prompts", "score_description", "verify_object"]


@dataclass(frozen=True)
class Verification:
    """Scores of the description and its alternatives (probabilities, best first)."""

    description: str
    passed: bool
    probability: float
    margin: float  # description minus the best alternative
    scores: tuple[tuple[str, float], ...]
    verifier: str

    @property
    def best_alternative(self) -> tuple[str, float]:
        return next((p, s) for p, s in self.scores if p != self.description)


def contrast_prompts(description: str, vocabulary: Sequence[str] | None = None) -> list[str]:
    """The description followed by its alternatives.

    With colour words: the same phrase in every other palette colour ("red
    cup" → "orange cup", "blue cup", ...). Without: the detector's other
    labels ("a mug" → "a bottle", ...), which only a CLIP-like verifier scores.
    """
    words = re.findall(r"[a-z]+", description.lower())
    asked = set(colour_words(description))
    if asked:
        base = " ".join(w for w in words if w not in COLOUR_WORDS)
        return [description] + [f"{c} {base}".strip() for c in BASIC_COLOURS if c not in asked]
    others = [v.lower() for v in vocabulary or () if v.lower() not in description.lower()]
    return [description, *others]


def score_description(
    perception: Perception,
    frame: Frame,
    target: FoundObject,
    description: str,
    alternatives: Sequence[str] | None = None,
) -> Verification:
    """Score without judging failure: grounding uses this on every candidate."""
    verifier = perception.verifier
    verifier.load()
    vocabulary = perception.detector.vocabulary
    prompts = (
        [description, *alternatives] if alternatives else contrast_prompts(description, vocabulary)
    )
    probs = np.asarray(verifier.score(frame, np.asarray(target.bbox), target.mask, prompts))
    order = np.argsort(-probs, kind="stable")
    best_other = max((float(probs[i]) for i in range(1, len(prompts))), default=0.0)
    margin = float(probs[0]) - best_other
    return Verification(
        description=description,
        passed=margin >= perception.config.verification.min_margin,
        probability=float(probs[0]),
        margin=margin,
        scores=tuple((prompts[i], round(float(probs[i]), 4)) for i in order),
        verifier=perception.config.verifier.backend,
    )


def says_nothing_new(description: str, target: FoundObject) -> bool:
    """True when ``description`` only repeats the target's label ("the table" of a Table).

    Any other word is an attribute the verifier must check, even a synonym:
    only a verifier like CLIP can confirm that a Coffee cup is a "mug".
    """
    words = set(re.findall(r"[a-z]+", description.lower())) - {"the", "a", "an", "any"}
    known = set(re.findall(r"[a-z]+", target.label.lower())) | {"object", "thing", "item"}
    return words <= known


def verify_object(
    perception: Perception,
    frame: Frame,
    target: FoundObject,
    description: str,
    alternatives: Sequence[str] | None = None,
) -> Verification | SkillFailure:
    """Passed Verification, or VERIFICATION_FAILED with every score as evidence."""
    if not description.strip():
        return SkillFailure(FailureCode.INVALID_INPUT, "the description to verify is empty")
    if says_nothing_new(description, target):
        # "the table" about a Table: the detector's label is all there is to check
        return Verification(
            description,
            True,
            target.score,
            0.0,
            ((description, round(target.score, 4)),),
            "detector label",
        )
    try:
        result = score_description(perception, frame, target, description.strip(), alternatives)
    except VlaskillsError as exc:  # e.g. the color verifier asked about a non-colour
        return exc.to_failure({"target": {"label": target.label, "bbox": list(target.bbox)}})
    if result.passed:
        return result
    alt, alt_score = result.best_alternative
    return SkillFailure(
        FailureCode.VERIFICATION_FAILED,
        f"'{description}' not confirmed: {result.probability:.2f} against '{alt}' "
        f"{alt_score:.2f} (needs a margin of {perception.config.verification.min_margin:.2f})",
        evidence={
            "scores": dict(result.scores),
            "margin": round(result.margin, 4),
            "verifier": result.verifier,
            "target": {
                "label": target.label,
                "score": round(target.score, 3),
                "bbox": [round(v, 1) for v in target.bbox],
            },
        },
        hints=(f"try query '{alt}'", "look from another angle or under better light"),
    )
