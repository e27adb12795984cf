"""The MiniLM text matcher on the SSD detector's Open Images vocabulary."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vlaskills.backends import TextMatcher
from vlaskills.failures import ModelMissingError
from vlaskills.perception_plugins.mobilenet_ssd import OIDV4_LABELS
from vlaskills.perception_plugins.text_matcher import (
    SYNONYMS,
    MiniLMTextMatcher,
    MiniLMTextMatcherParams,
    normalise,
)

VOCABULARY = OIDV4_LABELS[1:]  # the default detector's vocabulary
EMBEDDING_ONLY = "something to drink coffee from"


@pytest.fixture(scope="module")
def matcher(minilm_dir: Path) -> MiniLMTextMatcher:
    matcher = MiniLMTextMatcher(MiniLMTextMatcherParams(), minilm_dir)
    matcher.load()
    return matcher


def labels(matches: Sequence[Any]) -> list[str]:
    return [m.label for m in matches]


# query, acceptable best labels (empty: nothing may match), labels that must also be there,
# labels that must not be there
CASES = [
    ("mug", {"Mug"}, {"Coffee cup"}, set()),
    ("Mugs", {"Mug"}, {"Coffee cup"}, set()),
    ("the red mug", {"Mug"}, {"Coffee cup"}, set()),
    ("the mug on the desk", {"Mug"}, {"Coffee cup"}, {"Desk"}),
    ("water bottle", {"Bottle"}, set(), set()),
    (EMBEDDING_ONLY, {"Coffee cup", "Mug"}, set(), set()),
    ("cup of coffee", {"Coffee cup"}, {"Mug"}, set()),
    ("carton", {"Box"}, set(), set()),
    ("the person", {"Person"}, set(), set()),
    ("a laptop computer", {"Laptop"}, set(), {"Computer monitor", "Computer mouse"}),
    ("sneaker", {"Footwear"}, set(), set()),
    ("High-Heels!", {"High heels"}, {"Footwear"}, set()),
    ("car", {"Car"}, {"Vehicle"}, set()),
    ("automobile", {"Car", "Vehicle"}, set(), set()),
    ("coffee table", {"Table"}, set(), {"Coffee cup"}),
    ("kitten", {"Cat"}, set(), {"Dog"}),
    ("exercise bike", {"Stationary bicycle"}, set(), set()),
    ("giraffe", set(), set(), set()),
    ("banana", set(), set(), set()),
    ("television", set(), set(), set()),
    ("keyboard", set(), set(), set()),
]


@pytest.mark.model
@pytest.mark.parametrize(("query", "best", "also", "never"), CASES, ids=[c[0] for c in CASES])
def test_queries_map_to_labels(
    matcher: MiniLMTextMatcher, query: str, best: set[str], also: set[str], never: set[str]
) -> None:
    got = labels(matcher.match(query, VOCABULARY))
    if not best:
        assert got == []
        return
    assert got and got[0] in best, got
    assert also <= set(got), got
    assert not never & set(got), got
    assert len(got) == len(set(got)) <= 3


@pytest.mark.model
@pytest.mark.parametrize(
    ("query", "label", "method"),
    [
        ("Laptop", "Laptop", "exact"),
        ("the mugs", "Mug", "exact"),
        ("mug", "Coffee cup", "synonym"),
        ("cardboard boxes", "Box", "synonym"),
        (EMBEDDING_ONLY, "Coffee cup", "embedding"),
    ],
)
def test_methods_are_reported(
    matcher: MiniLMTextMatcher, query: str, label: str, method: str
) -> None:
    found = {m.label: m for m in matcher.match(query, VOCABULARY)}
    assert found[label].method == method
    assert found[label].query == query
    if method == "embedding":
        threshold = matcher.params.similarity_threshold
        assert threshold <= found[label].similarity < 1.0
    else:
        assert found[label].similarity == 1.0


@pytest.mark.model
def test_alternatives_say_what_was_close(matcher: MiniLMTextMatcher) -> None:
    matches = matcher.match(EMBEDDING_ONLY, VOCABULARY)
    alternatives = matches[0].alternatives
    assert 1 <= len(alternatives) <= 3
    assert all(m.alternatives == alternatives for m in matches)
    assert not {label for label, _ in alternatives} & set(labels(matches))
    cosines = [c for _, c in alternatives]
    assert cosines == sorted(cosines, reverse=True)
    assert cosines[0] <= matches[-1].similarity


@pytest.mark.model
def test_ranked_explains_a_miss(matcher: MiniLMTextMatcher) -> None:
    ranked = matcher.ranked("giraffe", VOCABULARY)
    assert [label for label, _ in ranked[:1]] == ["Cattle"]
    assert len(ranked) == len(VOCABULARY)
    assert ranked[0][1] < matcher.params.similarity_threshold


@pytest.mark.model
def test_threshold_is_respected(matcher: MiniLMTextMatcher, minilm_dir: Path) -> None:
    strict = MiniLMTextMatcher(MiniLMTextMatcherParams(similarity_threshold=0.99), minilm_dir)
    assert matcher.match(EMBEDDING_ONLY, VOCABULARY)
    assert strict.match(EMBEDDING_ONLY, VOCABULARY) == ()
    assert labels(strict.match("mug", VOCABULARY)) == ["Mug", "Coffee cup"]


@pytest.mark.model
def test_max_labels_caps_the_result(matcher: MiniLMTextMatcher, minilm_dir: Path) -> None:
    params = replace(matcher.params, max_labels=1)
    assert labels(MiniLMTextMatcher(params, minilm_dir).match("mug", VOCABULARY)) == ["Mug"]


@pytest.mark.model
def test_labels_keep_the_vocabulary_spelling(matcher: MiniLMTextMatcher) -> None:
    vocabulary = ("mug", "bottle", "box")  # no "Coffee cup": the synonym is skipped
    assert labels(matcher.match("The Mugs", vocabulary)) == ["mug"]
    assert labels(matcher.match("carton", vocabulary)) == ["box"]
    assert matcher.match("mug", ()) == ()


@pytest.mark.model
def test_label_embeddings_are_cached(
    matcher: MiniLMTextMatcher, minilm_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fresh = MiniLMTextMatcher(MiniLMTextMatcherParams(), minilm_dir)
    encoded: list[int] = []
    original = fresh._encoder.encode

    def counting(texts: Sequence[str]) -> np.ndarray:
        encoded.append(len(texts))
        return original(texts)

    monkeypatch.setattr(fresh._encoder, "encode", counting)
    fresh.match("mug", VOCABULARY)
    fresh.match("bottle", VOCABULARY)
    assert encoded == [1, len(VOCABULARY), 1]  # the labels once, then one query each


@pytest.mark.parametrize("query", ["", "   ", "\t\n"])
def test_blank_query_is_misuse(tmp_path: Path, query: str) -> None:
    matcher = MiniLMTextMatcher(MiniLMTextMatcherParams(), tmp_path)  # checked before loading
    with pytest.raises(ValueError, match="query"):
        matcher.match(query, VOCABULARY)


def test_is_a_text_matcher_and_loads_lazily(tmp_path: Path) -> None:
    matcher = MiniLMTextMatcher(MiniLMTextMatcherParams(), tmp_path / "absent")
    assert isinstance(matcher, TextMatcher)
    with pytest.raises(ModelMissingError, match="vlaskills models pull all_minilm_l6_v2"):
        matcher.match("mug", VOCABULARY)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("The Mugs!", "mug"),
        ("  a   Box ", "box"),
        ("high-heels", "high heel"),
        ("boxes", "box"),
        ("glasses", "glass"),
        ("puppies", "puppy"),
        ("some shoes", "shoe"),
        ("Computer mouse", "computer mouse"),
        ("the", ""),
    ],
)
def test_normalise(text: str, expected: str) -> None:
    assert normalise(text) == expected


def test_synonyms_point_at_the_default_vocabulary() -> None:
    # A typo in the table would silently never match.
    assert {label for targets in SYNONYMS.values() for label in targets} <= set(VOCABULARY)


@pytest.mark.parametrize(
    ("field", "value"),
    [("similarity_threshold", 1.5), ("max_labels", 0), ("margin", -0.1), ("model", "")],
)
def test_params_reject_nonsense(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        MiniLMTextMatcherParams(**{field: value})  # type: ignore[arg-type]
