"""Parse the phrases robots hear into noun, attributes, selector and relation.

    "grasp the second red box from the right next to the laptop"
      ignored: grasp · ordinal: 2 from right · colour: red · noun: box
      relation: next_to(laptop)

Grammar (deliberately small, word based): leading verbs are ignored; one
relation phrase splits the query into a head and a reference ("next to the
laptop"); the head holds determiner, ordinal, superlative, size, colours and
the noun phrase; a trailing position ("on the left", "in the middle") or
"from the right" completes ordinals. Anything the grammar cannot place is kept
in ``unparsed`` so the caller can say so instead of silently dropping it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .colour_terms import ALIASES, COLOUR_WORDS

__all__ = [
    "ANY_OBJECT",
    "SUPPORT_NOUNS",
    "ParsedQuery",
    "Relation",
    "parse_query",
    "support_reference",
]

# nouns that name no kind: "the thing on the table" is any object on the table
ANY_OBJECT = frozenset({"object", "objects", "thing", "things", "item", "items"})

_VERBS = {
    "find",
    "grasp",
    "grab",
    "pick",
    "get",
    "locate",
    "fetch",
    "take",
    "bring",
    "show",
    "look",
    "point",
    "reach",
    "hand",
    "give",
    "detect",
    "see",
    "select",
}
_VERB_FILLERS = {"up", "me", "for", "at", "to", "please"}
_DETERMINERS = {"the": "the", "a": "a", "an": "a", "any": "any", "some": "any", "one": "a"}
_ORDINAL_WORDS = (
    "first second third fourth fifth sixth seventh eighth ninth tenth eleventh twelfth"
).split()
# and "last"; numerals ("1st", "8th", "21st") are read by _ordinal
_ORDINALS = {**{word: n for n, word in enumerate(_ORDINAL_WORDS, start=1)}, "last": -1}
_SUPERLATIVES = {
    "largest": "largest",
    "biggest": "largest",
    "smallest": "smallest",
    "tiniest": "smallest",
    "nearest": "nearest",
    "closest": "nearest",
    "farthest": "farthest",
    "furthest": "farthest",
    "leftmost": "leftmost",
    "rightmost": "rightmost",
    "topmost": "topmost",
    "highest": "topmost",
    "lowest": "lowest",
    "bottommost": "lowest",
}
_SIZES = {
    "big": "large",
    "large": "large",
    "huge": "large",
    "small": "small",
    "little": "small",
    "tiny": "small",
}
COLOURS = COLOUR_WORDS
_POSITIONS = {
    "left": "left",
    "right": "right",
    "middle": "center",
    "center": "center",
    "centre": "center",
    "top": "top",
    "bottom": "bottom",
    "front": "front",
    "back": "back",
}
_SELF = {"robot", "me", "camera", "you", "us", "gripper"}

# relation phrases, longest first so "to the left of" wins over "left of"
_RELATIONS: tuple[tuple[str, str], ...] = tuple(
    sorted(
        {
            "next to": "next_to",
            "beside": "next_to",
            "besides": "next_to",
            "near": "next_to",
            "close to": "next_to",
            "by": "next_to",
            "nearest to": "nearest_to",
            "closest to": "nearest_to",
            "to the left of": "left_of",
            "left of": "left_of",
            "on the left of": "left_of",
            "to the right of": "right_of",
            "right of": "right_of",
            "on the right of": "right_of",
            "in front of": "in_front_of",
            "behind": "behind",
            "above": "above",
            "over": "above",
            "on top of": "on",
            "below": "below",
            "under": "below",
            "underneath": "below",
            "beneath": "below",
            "on": "on",
            "in": "in",
            "inside": "in",
            "at": "on",
            "nearest": "nearest_to",
            "closest": "nearest_to",
            "farthest from": "farthest_from",
            "furthest from": "farthest_from",
        }.items(),
        key=lambda kv: -len(kv[0].split()),
    )
)
# nouns that name a surface things rest on, and the words that pick one of several by height
SUPPORT_NOUNS = frozenset(
    {"table", "shelf", "shelves", "counter", "desk", "floor", "ground", "board", "worktop"}
)
_LEVELS = {
    "top": "top",
    "upper": "top",
    "highest": "top",
    "topmost": "top",
    "bottom": "bottom",
    "lower": "bottom",
    "lowest": "bottom",
    "bottommost": "bottom",
    "middle": "middle",
}


def support_reference(reference: str) -> tuple[str, str | None] | None:
    """("shelf", "bottom") for "bottom shelf", ("table", None) for "table": a relation's
    reference that names a support surface, with the level asked for; else None."""
    words = reference.lower().split()
    if not words or words[-1] not in SUPPORT_NOUNS:
        return None
    levels = [_LEVELS[w] for w in words[:-1] if w in _LEVELS]
    if len(levels) != len([w for w in words[:-1] if w not in ("the", "a")]):
        return None  # other words ("wooden table"): not only a level
    return words[-1], levels[0] if levels else None


_UNKNOWN_RELATIONS = {"between", "among", "with", "without", "across", "around", "against"}


@dataclass(frozen=True)
class Relation:
    """A relation to another object; ``reference`` None means the robot/camera itself."""

    kind: str  # next_to, nearest_to, farthest_from, left_of, right_of, in_front_of, behind,
    # above, below, on, in
    reference: str | None


@dataclass(frozen=True)
class ParsedQuery:
    text: str
    noun: str  # the noun phrase handed to the detector's text matcher ("coffee cup")
    colours: tuple[str, ...] = ()
    size: str | None = None  # "large" | "small"
    superlative: str | None = None  # largest, nearest, leftmost, ...
    ordinal: int | None = None  # 1-based; -1 is "last"
    ordinal_from: str | None = None  # left, right, top, bottom, front
    position: str | None = None  # left, right, center, top, bottom, front, back
    relation: Relation | None = None
    quantifier: str | None = None  # "the" (one definite object), "a"/"any" (any one)
    ignored: tuple[str, ...] = ()  # verbs and politeness, dropped on purpose
    unparsed: tuple[str, ...] = ()  # words the grammar could not place
    # True when the text names no noun ("the", "the red one", "\x01"): ``noun`` is then
    # "object" only as a placeholder; a caller must not read it as "any object"
    implicit_noun: bool = False

    @property
    def phrase(self) -> str:
        """What the object is, without determiner, selector or relation: "red cup".

        For messages ("no red cup in view") and for checking the object itself.
        """
        size = [] if self.size is None else [self.size]
        return " ".join([*size, *self.colours, self.noun])

    @property
    def is_plain(self) -> bool:
        """True when the query is only a noun phrase: no grounding needed."""
        return not (
            self.colours
            or self.size
            or self.superlative
            or self.ordinal
            or self.position
            or self.relation
        )


def _ordinal(word: str) -> int | None:
    """1-based position a word names ("eighth", "21st"; "last" is -1), else None."""
    if word in _ORDINALS:
        return _ORDINALS[word]
    match = re.fullmatch(r"([1-9][0-9]{0,2})(?:st|nd|rd|th)", word)
    return int(match.group(1)) if match else None


def _words(text: str) -> list[str]:
    return re.findall(r"[a-z0-9]+(?:'[a-z]+)?", text.lower())


_MODIFIERS = set(_DETERMINERS) | set(_ORDINALS) | set(_SUPERLATIVES) | set(_SIZES) | COLOURS


def _find_relation(words: list[str]) -> tuple[int, int, str] | None:
    """(start, end, kind) of the first relation phrase after the noun, not a position."""
    noun_at = next(
        (i for i, w in enumerate(words) if w not in _MODIFIERS and _ordinal(w) is None),
        len(words),
    )
    for i in range(noun_at + 1, len(words)):
        for phrase, kind in _RELATIONS:
            parts = phrase.split()
            if words[i : i + len(parts)] != parts:
                continue
            rest = words[i + len(parts) :]
            # "on the left", "in the middle", "at the top" are positions, not relations
            tail = [w for w in rest if w not in _DETERMINERS]
            if kind in ("on", "in") and tail and tail[0] in _POSITIONS and len(tail) == 1:
                continue
            if kind in ("on", "in") and tail[:1] == ["front"]:
                continue
            return i, i + len(parts), kind
    return None


def _strip_verbs(words: list[str]) -> tuple[list[str], list[str]]:
    ignored: list[str] = []
    while words and (words[0] in _VERBS or (ignored and words[0] in _VERB_FILLERS)):
        ignored.append(words.pop(0))
    return words, ignored


def _take_position(words: list[str]) -> tuple[list[str], str | None, str | None]:
    """Strip a trailing "on the left" / "in the middle" / "from the right"."""
    for lead in ("from", "on", "in", "at", "to"):
        if lead not in words:
            continue
        i = len(words) - 1 - words[::-1].index(lead)
        tail = [w for w in words[i + 1 :] if w not in _DETERMINERS and w != "side"]
        if len(tail) == 1 and tail[0] in _POSITIONS:
            place = _POSITIONS[tail[0]]
            return (
                words[:i],
                (place if lead == "from" else None),
                (None if lead == "from" else place),
            )
    return words, None, None


def parse_query(text: str) -> ParsedQuery:
    """Parse ``text``; never raises on odd input (unknown words land in ``unparsed``)."""
    words, ignored = _strip_verbs(_words(text))
    unparsed: list[str] = []

    words, ordinal_from, position = _take_position(words)
    relation = None
    found = _find_relation(words)
    if found is not None:
        start, end, kind = found
        reference_words, _, ref_position = _take_position(words[end:])
        if ref_position is not None and position is None:
            position = ref_position
        reference = " ".join(w for w in reference_words if w not in _DETERMINERS) or None
        if reference in _SELF:
            reference = None
        if kind in ("nearest_to", "farthest_from") and reference is None:
            relation = None  # "nearest to the robot" is a superlative
            superlative_from_relation = "nearest" if kind == "nearest_to" else "farthest"
        else:
            relation = Relation(kind, reference)
            superlative_from_relation = None
        words = words[:start]
    else:
        superlative_from_relation = None

    for i, word in enumerate(words):  # an unknown preposition: keep it visible
        if word in _UNKNOWN_RELATIONS and i > 0:
            unparsed.extend(words[i:])
            words = words[:i]
            break

    quantifier = None
    colours: list[str] = []
    size = superlative = None
    ordinal = None
    noun_words: list[str] = []
    for i, word in enumerate(words):
        after = words[i + 1] if i + 1 < len(words) else ""
        if word in ("and", "or") and colours and after in COLOURS and not noun_words:
            continue  # "red and white mug": two colours
        if word in _DETERMINERS and not noun_words and quantifier is None:
            quantifier = _DETERMINERS[word]
        elif _ordinal(word) is not None and not noun_words:
            ordinal = _ordinal(word)
        elif word in _SUPERLATIVES and not noun_words:
            superlative = _SUPERLATIVES[word]
        elif word in _SIZES and not noun_words:
            size = _SIZES[word]
        elif word in COLOURS and not noun_words:
            colours.append(ALIASES.get(word, word))
        elif word in _POSITIONS and word in ("left", "right") and not noun_words:
            position = _POSITIONS[word]  # "the left cup"
        elif word in _DETERMINERS or (word in _VERB_FILLERS and not noun_words):
            unparsed.append(word)
        else:
            noun_words.append(word)
    superlative = superlative or superlative_from_relation
    if ordinal is not None and ordinal_from is None and position in ("left", "right"):
        ordinal_from, position = position, None  # "the second box on the right"
    noun = " ".join(noun_words) or "object"
    return ParsedQuery(
        text=text,
        noun=noun,
        colours=tuple(dict.fromkeys(colours)),
        size=size,
        superlative=superlative,
        ordinal=ordinal,
        ordinal_from=ordinal_from,
        position=position,
        relation=relation,
        quantifier=quantifier,
        ignored=tuple(ignored),
        unparsed=tuple(unparsed),
        implicit_noun=not noun_words,
    )
