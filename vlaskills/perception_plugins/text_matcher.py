"""Closed-vocabulary text matcher: a user's words → a closed-set detector's labels.

Evidence, strongest first:

1. exact: the query equals a label after :func:`normalise` (case, articles,
   plurals, punctuation). If the whole query does not match, its head noun is
   tried: the words before a preposition, then shorter and shorter tails
   ("the red mug on the desk" → "red mug" → "mug").
2. synonym: the same phrase is in :data:`SYNONYMS` ("mug" → Mug and Coffee cup).
3. embedding: MiniLM cosine similarity between the query and each label
   written as ``LABEL_TEMPLATE``; labels at or above the threshold, and within
   ``margin`` of the best match, qualify.

Exact and synonym matches have similarity 1.0, so once one is found an
embedding match must reach ``1 - margin`` to join it: the lexical answer is
not diluted by look-alike labels ("coffee table" is a Table, not a Coffee cup).
"""

from __future__ import annotations

import functools
import re
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..hookspecs import hookimpl
from ..models import ModelStore
from ..types import TextMatch
from .minilm import SentenceEncoder

__all__ = ["SYNONYMS", "MiniLMTextMatcher", "MiniLMTextMatcherParams", "normalise"]

# Measured on 39 paraphrase queries vs 41 unrelated ones over a 23-label Open
# Images vocabulary: the photo template separates them best (AUC 0.976 vs 0.966
# for the bare label; unrelated queries top out at 0.38-0.41 instead of 0.55-0.69).
LABEL_TEMPLATE = "a photo of a {label}"

# Phrase → labels it may mean; keys are normalised on import, and labels absent
# from the detector's vocabulary are skipped. For words the embedding scores
# too low (carton 0.27, woman 0.40) and for overlapping classes a detector
# confuses (a mug is often boxed as "Coffee cup", a car as "Vehicle").
SYNONYMS: Mapping[str, tuple[str, ...]] = {
    "cup": ("Mug", "Coffee cup"),
    "mug": ("Mug", "Coffee cup"),
    "teacup": ("Coffee cup", "Mug"),
    "coffee mug": ("Mug", "Coffee cup"),
    "coffee cup": ("Coffee cup", "Mug"),
    "carton": ("Box",),
    "package": ("Box",),
    "parcel": ("Box",),
    "cardboard box": ("Box",),
    "water bottle": ("Bottle",),
    "flask": ("Bottle",),
    "sneaker": ("Footwear",),
    "shoe": ("Footwear",),
    "boot": ("Footwear",),
    "high heel": ("Footwear",),
    "monitor": ("Computer monitor",),
    "screen": ("Computer monitor",),
    "display": ("Computer monitor",),
    "mouse": ("Computer mouse",),
    "laptop computer": ("Laptop",),
    "notebook computer": ("Laptop",),
    "human": ("Person",),
    "man": ("Person",),
    "men": ("Person",),
    "woman": ("Person",),
    "women": ("Person",),
    "people": ("Person",),
    "child": ("Person",),
    "bike": ("Bicycle",),
    "exercise bike": ("Stationary bicycle",),
    "car": ("Vehicle",),
    "truck": ("Vehicle",),
    "cow": ("Cattle",),
}

_ARTICLES = frozenset({"the", "a", "an", "any", "some"})
# A phrase's head noun comes before these: "cup of coffee", "the mug on the desk".
_PREPOSITIONS = frozenset(
    {"of", "on", "in", "at", "by", "near", "under", "with", "from", "behind", "beside", "next"}
)
_MAX_CACHED_VOCABULARIES = 8
_MAX_CACHED_QUERIES = 256


def _singular(word: str) -> str:
    if len(word) <= 3 or word.endswith(("ss", "us", "is")):
        return word
    if word.endswith("ies") and len(word) > 4:
        return word[:-3] + "y"
    if word.endswith(("xes", "ches", "shes", "sses", "zes")):
        return word[:-2]
    return word.removesuffix("s")


def normalise(text: str) -> str:
    """Lower-case words without punctuation, articles or plural "s": "The Mugs!" → "mug"."""
    words = re.findall(r"[a-z0-9]+", text.lower())
    return " ".join(_singular(w) for w in words if w not in _ARTICLES)


_SYNONYM_INDEX: dict[str, tuple[str, ...]] = {normalise(k): v for k, v in SYNONYMS.items()}


def _head_phrases(normalised: str) -> list[str]:
    """The whole phrase, then the words before a preposition and their tails."""
    words = normalised.split()
    phrases = [normalised] if normalised else []
    cut = next((i for i, w in enumerate(words) if w in _PREPOSITIONS), len(words))
    head = words[:cut] if cut > 0 else words
    phrases += [" ".join(head[i:]) for i in range(len(head))]
    return list(dict.fromkeys(phrases))


@dataclass(frozen=True)
class MiniLMTextMatcherParams:
    # Cosine to LABEL_TEMPLATE, on the measurements above: unrelated queries
    # peak at 0.41 (sofa → Chair) apart from horse/sheep → Cattle (0.45/0.51),
    # and 87% of the paraphrases' right labels reach 0.45 (kitten → Cat 0.52,
    # truck → Vehicle 0.48; novel → Book 0.43 does not). Balanced accuracy on
    # that set peaks at 0.39, but within 0.01 of unrelated words (traffic light
    # 0.385), so it would not carry over; synonyms cover low-scoring words.
    similarity_threshold: float = 0.45
    max_labels: int = 3  # at most this many labels per query
    # Embedding matches further than this below the best match are dropped:
    # "a laptop computer" ranks Laptop 0.74, then Computer monitor 0.52.
    margin: float = 0.15
    model: str = "all_minilm_l6_v2"  # model-registry name of the sentence encoder

    def __post_init__(self) -> None:
        if not -1.0 <= self.similarity_threshold <= 1.0:
            raise ValueError(
                f"similarity_threshold: expected a cosine in [-1, 1], got "
                f"{self.similarity_threshold}"
            )
        if self.max_labels < 1:
            raise ValueError(f"max_labels: expected a positive integer, got {self.max_labels}")
        if not 0.0 <= self.margin <= 2.0:
            raise ValueError(f"margin: expected a cosine gap in [0, 2], got {self.margin}")
        if not self.model:
            raise ValueError("model: expected a model name, got ''")


class MiniLMTextMatcher:
    """Implements :class:`vlaskills.backends.TextMatcher` with all-MiniLM-L6-v2.

    Construction is cheap; ``load()`` (or the first ``match``) loads the encoder.
    Label embeddings are cached per vocabulary.
    """

    def __init__(self, params: MiniLMTextMatcherParams, model_dir: Path | ModelStore) -> None:
        self.params = params
        # from the registry a ModelStore arrives: the model is verified (sha256) on load
        self._store = model_dir if isinstance(model_dir, ModelStore) else None
        folder = self._store.folder(params.model) if self._store else Path(model_dir)  # type: ignore[arg-type]
        self._encoder = SentenceEncoder(folder, name=params.model)
        self._cache: OrderedDict[tuple[str, ...], np.ndarray] = OrderedDict()
        self._queries: OrderedDict[str, np.ndarray] = OrderedDict()

    def load(self) -> None:
        if self._store is not None and not self._encoder.loaded:
            self._store.require(self.params.model)
        self._encoder.load()

    def match(self, query: str, vocabulary: Sequence[str]) -> tuple[TextMatch, ...]:
        """Every label the query may mean, best first (at most ``max_labels``).

        Each match carries the same ``alternatives``: up to 3 (label, cosine)
        pairs, best first, of the labels that did not make it.
        """
        text = query.strip()
        if not text:
            raise ValueError(f"query: expected some words, got {query!r}")
        labels = tuple(dict.fromkeys(vocabulary))
        if not labels:
            return ()
        ranked = self.ranked(text, labels)
        cosine_of = dict(ranked)
        # Exact first, then synonyms by cosine: "cup of coffee" → Coffee cup before Mug.
        lexical = sorted(
            _lexical(text, labels), key=lambda hit: (hit[1] != "exact", -cosine_of[hit[0]])
        )
        chosen: dict[str, tuple[float, str]] = {label: (1.0, method) for label, method in lexical}
        best = 1.0 if chosen else ranked[0][1]
        floor = max(self.params.similarity_threshold, best - self.params.margin)
        for label, cosine in ranked:
            if cosine >= floor and label not in chosen:
                chosen[label] = (cosine, "embedding")
        kept = list(chosen.items())[: self.params.max_labels]
        names = {label for label, _ in kept}
        alternatives = tuple((label, c) for label, c in ranked if label not in names)[:3]
        return tuple(
            TextMatch(query, label, similarity, method, alternatives)
            for label, (similarity, method) in kept
        )

    def ranked(self, query: str, vocabulary: Sequence[str]) -> tuple[tuple[str, float], ...]:
        """Every label with its embedding cosine to ``query``, best first.

        Also what a caller can show when ``match`` found nothing.
        """
        labels = tuple(dict.fromkeys(vocabulary))
        if not labels:
            return ()
        query_vec = self._query_embedding(query.strip())  # (384,)
        cosines = self._label_embeddings(labels) @ query_vec  # (L,)
        order = np.argsort(-cosines, kind="stable")
        return tuple((labels[i], float(cosines[i])) for i in order)

    def _query_embedding(self, query: str) -> np.ndarray:
        """A robot asks for the same thing frame after frame: remember recent queries."""
        vec = self._queries.get(query)
        if vec is None:
            self.load()
            vec = self._encoder.encode([query])[0]
            self._queries[query] = vec
            if len(self._queries) > _MAX_CACHED_QUERIES:
                self._queries.popitem(last=False)
        else:
            self._queries.move_to_end(query)
        return vec

    def _label_embeddings(self, labels: tuple[str, ...]) -> np.ndarray:
        """(L, 384) unit vectors of the templated labels, computed once per vocabulary."""
        cached = self._cache.get(labels)
        if cached is None:
            texts = [LABEL_TEMPLATE.format(label=label.lower()) for label in labels]
            self.load()
            cached = self._encoder.encode(texts)
            self._cache[labels] = cached
            if len(self._cache) > _MAX_CACHED_VOCABULARIES:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(labels)
        return cached


@functools.lru_cache(maxsize=_MAX_CACHED_VOCABULARIES)
def _normalised_labels(labels: tuple[str, ...]) -> dict[str, str]:
    """normalised label → label, once per vocabulary (every query would redo it)."""
    return {normalise(label): label for label in labels}


def _lexical(query: str, labels: tuple[str, ...]) -> list[tuple[str, str]]:
    """(label, "exact" | "synonym") pairs for the first head phrase that has any."""
    by_norm = _normalised_labels(labels)
    for phrase in _head_phrases(normalise(query)):
        hits: dict[str, str] = {}
        if phrase in by_norm:
            hits[by_norm[phrase]] = "exact"
        for target in _SYNONYM_INDEX.get(phrase, ()):
            label = by_norm.get(normalise(target))
            if label is not None and label not in hits:
                hits[label] = "synonym"
        if hits:
            return list(hits.items())
    return []


@hookimpl
def register_text_matchers(register: Any) -> None:
    register(
        "minilm",
        MiniLMTextMatcher,
        params=MiniLMTextMatcherParams,
        models=("all_minilm_l6_v2",),
        description="exact → synonym → all-MiniLM-L6-v2 similarity onto closed labels",
    )
