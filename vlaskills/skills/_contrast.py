"""The configured verifier's contrastive scores: a description against its alternatives.

Private to the skills: grounding filters candidates by colour with it, and
verify_object checks colours and attributes with it.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..failures import InputError
from ..hints import Hint
from ..perception.colour_terms import BASIC_COLOURS, COLOUR_WORDS, colour_words
from ..runtime import Perception
from ..types import Frame
from .results import FoundObject

__all__ = ["GRAMMAR_WORDS", "Check", "Verification", "contrast_prompts", "score_description"]

GRAMMAR_WORDS = frozenset({"the", "a", "an", "any", "some", "of", "for", "with", "and", "or"})


@dataclass(frozen=True)
class Check:
    """One part of a description and how it was checked.

    words: the words of the description it covers ("red"); scores: what the
    checker saw, best first (prompt or "<label> (re-detected)" → score).
    """

    words: str
    verifier: str
    passed: bool
    probability: float
    margin: float  # the checked words' score minus the best contrasting score
    scores: tuple[tuple[str, float], ...]
    against: str  # the best contrasting prompt or label ("" when nothing contrasted)


@dataclass(frozen=True)
class Verification:
    """Scores of the description and its alternatives (probabilities, best first).

    With several checks (colour, category, ...) ``probability`` and ``margin``
    are the weakest check's, ``scores`` holds every check's scores and
    ``checks`` each one on its own.
    """

    description: str
    passed: bool
    probability: float
    margin: float  # description minus the best alternative
    scores: tuple[tuple[str, float], ...]
    verifier: str
    checks: tuple[Check, ...] = ()

    @property
    def best_alternative(self) -> tuple[str, float] | None:
        """The closest contender (prompt or label, score); None when nothing contrasted.

        With checks: the weakest check's contender ("Table" against the noun).
        """
        if self.checks:
            weakest = min(self.checks, key=lambda c: c.margin)
            if not weakest.against:
                return None
            return weakest.against, round(weakest.probability - weakest.margin, 4)
        return next(((p, s) for p, s in self.scores if p != self.description), None)


def contrast_prompts(description: str, vocabulary: Sequence[str] | None = None) -> list[str]:
    """The description followed by its alternatives.

    With colour words: the same object in every other palette colour ("the
    red cup" → "red cup", "orange cup", "blue cup", ...). Without: the
    detector's other labels ("a mug" → "a mug", "bottle", ...), which only a
    CLIP-like verifier scores.
    """
    asked = set(colour_words(description))
    if asked:
        words = re.findall(r"[a-z]+", description.lower())
        base = " ".join(w for w in words if w not in COLOUR_WORDS and w not in GRAMMAR_WORDS)
        phrase = " ".join([*[w for w in words if w in COLOUR_WORDS], base]).strip()
        return [phrase] + [f"{c} {base}".strip() for c in BASIC_COLOURS if c not in asked]
    others = [v.lower() for v in vocabulary or () if v.lower() not in description.lower()]
    return [description, *others]


def score_description(
    perception: Perception,
    frame: Frame,
    target: FoundObject,
    description: str,
    alternatives: Sequence[str] | None = None,
) -> Verification:
    """The configured verifier's contrastive scores; grounding uses this on every candidate.

    Judges nothing but the margin: ``passed`` here means only that the
    verifier preferred ``description``. Raises BACKEND_UNAVAILABLE when the
    verifier cannot score the prompts (the color verifier and "ceramic").
    """
    verifier = perception.verifier
    verifier.load()
    vocabulary = perception.detector.vocabulary
    prompts = _prompts(description, alternatives, vocabulary)
    description = prompts[0]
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


def _prompts(
    description: str, alternatives: Sequence[str] | None, vocabulary: Sequence[str] | None
) -> list[str]:
    if not alternatives:
        return contrast_prompts(description, vocabulary)
    own = _norm(description)
    others = [a.strip() for a in alternatives if isinstance(a, str) and a.strip()]
    others = list(dict.fromkeys(a for a in others if _norm(a) != own))
    if not others:
        raise InputError(
            "the alternatives must differ from the description: a description cannot be "
            "contrasted with itself",
            hints=[
                Hint.fix_input(
                    "pass alternatives such as 'blue cup' for 'red cup', or none",
                    "alternatives",
                ),
            ],
        )
    return [description, *others]


def _norm(text: str) -> str:
    return " ".join(w for w in re.findall(r"[a-z0-9]+", text.lower()) if w not in GRAMMAR_WORDS)
