"""The basic colour terms vlaskills speaks: one list for the parser, verifiers and hints."""

from __future__ import annotations

import re

__all__ = ["ALIASES", "BASIC_COLOURS", "COLOUR_WORDS", "colour_words"]

BASIC_COLOURS = ("red", "orange", "yellow", "green", "blue", "purple", "pink", "brown",
                 "white", "gray", "black")  # fmt: skip
ALIASES = {"grey": "gray", "violet": "purple", "cyan": "blue", "beige": "brown"}
COLOUR_WORDS = frozenset(BASIC_COLOURS) | frozenset(ALIASES)


def colour_words(text: str) -> list[str]:
    """The basic colour terms in ``text``, aliases resolved, in order ("grey mug" → [gray])."""
    words = re.findall(r"[a-z]+", text.lower())
    return [ALIASES.get(w, w) for w in words if w in COLOUR_WORDS]
