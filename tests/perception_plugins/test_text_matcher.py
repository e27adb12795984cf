"""The text matcher: WordNet relations onto closed vocabularies, MiniLM only for unknown words.

The relation table below is the measurement the issue asks for: (query,
label, expected relation) over the fused Open Images + COCO vocabulary.
``test_relation_table_confusion`` prints the confusion counts; no sibling,
cousin or unrelated pair may ever be a match.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vlaskills.backends import TextMatcher
from vlaskills.failures import ModelMissingError
from vlaskills.models import ModelStore
from vlaskills.perception.label_overrides import COCO80_LABELS
from vlaskills.perception_plugins.mobilenet_ssd import OIDV4_LABELS
from vlaskills.perception_plugins.text_matcher import (
    LabelLookup,
    MiniLMTextMatcher,
    MiniLMTextMatcherParams,
    normalise,
)

VOCABULARY = OIDV4_LABELS[1:]  # the default detector's vocabulary
FUSED = tuple(dict.fromkeys(VOCABULARY + COCO80_LABELS))  # a fused detector's union
EMBEDDING_ONLY = "iphone"  # WordNet 3.1 does not know it; MiniLM: cell phone 0.54


@pytest.fixture(scope="module")
def matcher(model_store: ModelStore) -> MiniLMTextMatcher:
    matcher = MiniLMTextMatcher(MiniLMTextMatcherParams(), model_store)
    matcher.load()
    return matcher


def labels(matches: Sequence[Any]) -> list[str]:
    return [m.label for m in matches]


S, H, E, R, D = "same", "hyponym", "hypernym", "related", "different"
# (query, label, expected): same / hyponym are matches; hypernym is weak; related
# is a sibling or cousin (never a match); different is related or nothing at all.
# fmt: off
PAIRS = [
    # the same thing: synonyms, plurals, head nouns of longer phrases
    ("mug", "Mug", S), ("mug", "cup", S), ("mug", "Coffee cup", S), ("mugs", "Mug", S),
    ("the red mug on the desk", "Mug", S), ("the red mug on the desk", "cup", S),
    ("motorbike", "motorcycle", S), ("motorbikes", "motorcycle", S), ("sofa", "couch", S),
    ("a sofa", "couch", S), ("television", "tv", S), ("televisions", "tv", S), ("tv set", "tv", S),
    ("cellphone", "cell phone", S), ("mobile phone", "cell phone", S),
    ("cellular phone", "cell phone", S), ("automobile", "car", S), ("automobile", "Car", S),
    ("bicycles", "bicycle", S), ("aeroplane", "airplane", S), ("doughnut", "donut", S),
    ("icebox", "refrigerator", S), ("microwave oven", "microwave", S), ("necktie", "tie", S),
    ("knapsack", "backpack", S), ("purse", "handbag", S), ("hair dryer", "hair drier", S),
    ("blow dryer", "hair drier", S), ("remote control", "remote", S),
    ("laptop computer", "laptop", S), ("notebook computer", "Laptop", S),
    ("teddy", "teddy bear", S), ("people", "person", S), ("individual", "person", S),
    ("someone", "Person", S), ("human", "person", S), ("cow", "Cattle", S), ("cattle", "cow", S),
    ("mouse", "mouse", S), ("mouse", "Computer mouse", S), ("computer mouse", "mouse", S),
    ("mice", "Computer mouse", S), ("dogs", "dog", S), ("the cats", "cat", S), ("ski", "skis", S),
    ("shoe", "Footwear", S), ("shoes", "Footwear", S), ("coffee mug", "Mug", S),
    ("coffee cup", "Coffee cup", S), ("wineglass", "wine glass", S),
    ("wine glasses", "wine glass", S), ("tennis racquet", "tennis racket", S),
    ("fireplug", "fire hydrant", S), ("stoplight", "traffic light", S),
    ("traffic signal", "traffic light", S), ("pot plant", "potted plant", S),
    ("potted plants", "potted plant", S), ("boxes", "Box", S), ("a cardboard box", "Box", S),
    ("the box on the table", "Box", S), ("cup of coffee", "cup", S), ("bike", "bicycle", S),
    ("bike", "motorcycle", S), ("bike", "Bicycle", S), ("exercise bike", "Stationary bicycle", S),
    ("books", "Book", S), ("monitor", "Computer monitor", S),
    ("computer screen", "Computer monitor", S), ("High-Heels!", "High heels", S),
    ("boots", "Boot", S), ("bottles", "bottle", S), ("sandwiches", "sandwich", S),
    ("the person", "Person", S), ("teacup", "cup", S), ("coffee cup", "cup", S),
    # the label is a kind of what the query names
    ("animal", "cat", H), ("animal", "dog", H), ("animal", "Cattle", H), ("animal", "horse", H),
    ("animal", "bird", H), ("animal", "giraffe", H), ("animals", "sheep", H),
    ("vehicle", "car", H), ("vehicle", "motorcycle", H), ("vehicle", "truck", H),
    ("vehicle", "bicycle", H), ("vehicle", "Car", H), ("vehicle", "boat", H),
    ("vehicle", "airplane", H), ("motor vehicle", "car", H), ("motor vehicle", "truck", H),
    ("furniture", "chair", H), ("furniture", "couch", H), ("furniture", "bed", H),
    ("furniture", "Table", H), ("furniture", "Desk", H), ("fruit", "apple", H),
    ("fruit", "banana", H), ("fruit", "orange", H), ("fruits", "apple", H),
    ("container", "bottle", H), ("container", "cup", H), ("container", "Box", H),
    ("cup", "Mug", H), ("cup", "Coffee cup", H), ("cup of coffee", "Coffee cup", H),
    ("shoe", "High heels", H), ("seat", "chair", H), ("seat", "bench", H),
    ("computer", "laptop", H), ("mammal", "dog", H), ("carnivore", "cat", H),
    ("feline", "cat", H), ("canine", "dog", H), ("equine", "zebra", H), ("ruminant", "giraffe", H),
    ("food", "pizza", H), ("food", "sandwich", H), ("vegetable", "broccoli", H),
    ("vegetable", "carrot", H), ("kitchen appliance", "toaster", H),
    ("kitchen appliance", "microwave", H), ("cutlery", "fork", H), ("cutlery", "spoon", H),
    ("glass", "wine glass", H), ("footwear", "Boot", H), ("footwear", "High heels", H),
    ("timepiece", "clock", H), ("ball", "sports ball", H), ("plant", "potted plant", H),
    # the label is more general: weak, needs confirmation
    ("motorcycle", "Vehicle", E), ("truck", "Vehicle", E), ("sneaker", "Footwear", E),
    ("sneakers", "Footwear", E), ("kitten", "cat", E), ("kitten", "Cat", E), ("puppy", "dog", E),
    ("man", "person", E), ("woman", "Person", E), ("boy", "person", E), ("poodle", "dog", E),
    ("siamese cat", "cat", E), ("sports car", "car", E), ("limousine", "car", E),
    ("pickup truck", "truck", E), ("fire engine", "truck", E), ("carton", "Box", E),
    ("water bottle", "bottle", E), ("wine bottle", "Bottle", E),
    ("armchair", "chair", E), ("rocking chair", "chair", E), ("coffee table", "Table", E),
    ("cheeseburger", "sandwich", E), ("high heels", "Footwear", E), ("boot", "Footwear", E),
    ("airliner", "airplane", E), ("canoe", "boat", E), ("parrot", "bird", E), ("eagle", "bird", E),
    ("pony", "horse", E), ("polar bear", "bear", E), ("the motorcycle on the left", "Vehicle", E),
    # siblings and cousins: different objects, never a match
    ("motorcycle", "bicycle", R), ("motorcycle", "Bicycle", R), ("motorcycle", "car", R),
    ("motorcycle", "truck", R), ("cup", "bowl", R), ("cup", "wine glass", R), ("cup", "bottle", R),
    ("mug", "bowl", R), ("mug", "bottle", R), ("mug", "Bottle", R), ("dog", "cat", R),
    ("dog", "Cat", R), ("cat", "dog", R), ("truck", "car", R), ("car", "truck", R),
    ("tv", "Computer monitor", R), ("television", "Computer monitor", R), ("monitor", "tv", R),
    ("sofa", "chair", R), ("couch", "bench", R), ("bottle", "Box", R), ("a bottle", "Box", R),
    ("bottle", "cup", R), ("bottle", "vase", R), ("sheep", "cow", R), ("giraffe", "Cattle", R),
    ("bowl", "cup", R), ("wine glass", "cup", R), ("shoe", "Boot", R), ("sneaker", "Boot", R),
    ("desk", "Table", E), ("table", "Desk", H), ("kitten", "bear", R),
    ("the red mug on the desk", "bowl", R), ("motorbike", "car", R),
    # different things WordNet may not even relate: never a match, never weak
    ("mug", "wine glass", D), ("motorcycle", "Person", D), ("dog", "hot dog", D),
    ("dogs", "hot dog", D), ("bottle", "Person", D), ("laptop", "Person", D),
    ("pot", "toilet", D), ("machine", "car", D), ("wheel", "bicycle", D), ("can", "toilet", D),
    ("board", "dining table", D), ("plate", "frisbee", D), ("coffee", "Coffee cup", D),
    ("tea", "cup", D), ("glasses", "wine glass", D), ("reading glasses", "wine glass", D),
    ("exercise bike", "bicycle", D), ("bicycle", "Stationary bicycle", D), ("mouse", "cat", D),
    ("monitor", "Person", D), ("horse", "zebra", D), ("apple", "orange", D),
    ("apple", "laptop", D), ("orange", "apple", D), ("banana", "Person", D),
    ("giraffe", "dog", D), ("keyboard", "laptop", D), ("cell phone", "tv", D),
    ("bike", "car", D), ("bike", "truck", D), ("motorcycle", "skateboard", D),
    ("the woman", "Person", E),
]
# fmt: on

_MATCH_METHODS = {"exact": S, "synonym": S, "hyponym": H}


def predicted(lookup: LabelLookup, label: str) -> str:
    """What the matcher made of ``label``: same, hyponym, embedding, hypernym, related, none."""
    for m in lookup.matches:
        if m.label == label:
            return _MATCH_METHODS.get(m.method, m.method)
    if label in labels(lookup.weak):
        return E
    if label in labels(lookup.related):
        return R
    return "none"


def _agrees(expected: str, got: str) -> bool:
    return got == expected or (expected == D and got in (R, "none"))


@pytest.mark.model
@pytest.mark.parametrize(
    ("query", "label", "expected"), PAIRS, ids=[f"{q}->{x}" for q, x, _ in PAIRS]
)
def test_relation_table(matcher: MiniLMTextMatcher, query: str, label: str, expected: str) -> None:
    assert label in FUSED
    got = predicted(matcher.lookup(query, FUSED), label)
    assert _agrees(expected, got), f"{query!r} → {label}: expected {expected}, got {got}"


@pytest.mark.model
def test_relation_table_confusion(matcher: MiniLMTextMatcher) -> None:
    """The measurement: no sibling, cousin or unrelated label is ever a match or weak."""
    assert len(PAIRS) >= 150 and len(set(PAIRS)) == len(PAIRS)
    confusion: Counter[tuple[str, str]] = Counter()
    for query, label, expected in PAIRS:
        confusion[expected, predicted(matcher.lookup(query, FUSED), label)] += 1
    columns = (S, H, "embedding", E, R, "none")
    print("\nexpected \\ got  " + "  ".join(f"{c:>9}" for c in columns))
    for row in (S, H, E, R, D):
        print(f"{row:15}  " + "  ".join(f"{confusion[row, c]:9d}" for c in columns))
    for row in (R, D):
        assert sum(confusion[row, c] for c in (S, H, "embedding", E)) == 0
    agree = sum(n for (row, got), n in confusion.items() if _agrees(row, got))
    assert agree == len(PAIRS)


# Queries on the default SSD vocabulary: acceptable best labels (empty: nothing may
# match), labels that must also match, labels that must not.
CASES = [
    ("mug", {"Mug"}, {"Coffee cup"}, set()),
    ("Mugs", {"Mug"}, {"Coffee cup"}, set()),
    ("the red mug", {"Mug"}, {"Coffee cup"}, set()),
    ("the mug on the desk", {"Mug"}, {"Coffee cup"}, {"Desk"}),
    ("cup of coffee", {"Coffee cup", "Mug"}, {"Mug", "Coffee cup"}, set()),
    ("the person", {"Person"}, set(), set()),
    ("a laptop computer", {"Laptop"}, set(), {"Computer monitor", "Computer mouse"}),
    ("shoe", {"Footwear"}, set(), {"Boot"}),
    ("High-Heels!", {"High heels"}, set(), set()),
    ("car", {"Car"}, set(), {"Vehicle"}),
    ("automobile", {"Car"}, set(), {"Vehicle"}),
    ("exercise bike", {"Stationary bicycle"}, set(), {"Bicycle"}),
    ("bike", {"Bicycle"}, set(), {"Stationary bicycle", "Car"}),
    ("motorcycle", set(), set(), set()),  # Bicycle is a sibling, Vehicle only weak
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
    got = labels(m for m in matcher.match(query, VOCABULARY) if not m.is_weak)
    if not best:
        assert got == []
        return
    assert got and got[0] in best, got
    assert also <= set(got), got
    assert not never & set(got), got
    assert len(got) == len(set(got))


@pytest.mark.model
@pytest.mark.parametrize(
    ("query", "label", "method"),
    [
        ("Laptop", "Laptop", "exact"),
        ("the mugs", "Mug", "exact"),
        ("mug", "Coffee cup", "synonym"),
        ("cardboard boxes", "Box", "exact"),
        ("animal", "Cat", "hyponym"),
        ("motorcycle", "Vehicle", "hypernym"),
        ("kitten", "Cat", "hypernym"),
    ],
)
def test_methods_are_reported(
    matcher: MiniLMTextMatcher, query: str, label: str, method: str
) -> None:
    found = {m.label: m for m in matcher.match(query, VOCABULARY)}
    assert found[label].method == method
    assert found[label].query == query
    assert found[label].similarity == 1.0
    assert found[label].is_weak == (method == "hypernym")


@pytest.mark.model
def test_weak_candidates_come_after_the_matches(matcher: MiniLMTextMatcher) -> None:
    got = matcher.match("the motorcycle", FUSED)
    assert labels(got) == ["motorcycle", "Vehicle"]
    assert [m.is_weak for m in got] == [False, True]
    assert "bicycle" not in labels(got) and "Bicycle" not in labels(got)


@pytest.mark.model
def test_related_labels_are_ordered_by_closeness_not_score(matcher: MiniLMTextMatcher) -> None:
    related = matcher.related("motorcycle", COCO80_LABELS)
    names = labels(related)
    assert names[:2] == ["car", "truck"]  # motor vehicles, 2 steps apart
    assert "bicycle" in names and "skateboard" in names
    assert [r.steps for r in related] == sorted(r.steps for r in related)
    assert all(r.relation == "related" for r in related)
    assert not set(names) & set(labels(matcher.match("motorcycle", COCO80_LABELS)))


@pytest.mark.model
def test_an_ambiguous_word_reports_its_senses(matcher: MiniLMTextMatcher) -> None:
    found = matcher.lookup("a bike", COCO80_LABELS)
    assert set(labels(found.matches)) == {"bicycle", "motorcycle"}
    assert found.ambiguous == (("motorcycle",), ("bicycle",))  # WordNet's sense order
    assert found.sense_of("motorcycle") == 1 and found.sense_of("bicycle") == 2
    # one meaning in the vocabulary: not ambiguous
    assert matcher.lookup("bike", VOCABULARY).ambiguous == ()
    # one sense behind every label: not ambiguous either
    assert matcher.lookup("mug", FUSED).ambiguous == ()
    assert matcher.lookup("animal", FUSED).ambiguous == ()


@pytest.mark.model
def test_generic_and_shape_labels_never_satisfy_a_specific_noun(
    matcher: MiniLMTextMatcher,
) -> None:
    vocabulary = ("object", "cylinder", "box", "bottle", "thing")
    bottle = matcher.match("a bottle", vocabulary)
    assert labels(m for m in bottle if not m.is_weak) == ["bottle"]
    # more general: weak (a bottle is a cylinder: label_overrides.EXTRA_HYPERNYMS)
    assert {m.label for m in bottle if m.is_weak} <= {"object", "thing", "cylinder"}
    assert labels(matcher.match("a cardboard box", vocabulary))[:1] == ["box"]
    assert labels(matcher.match("object", vocabulary))[:1] == ["object"]
    for query in ("a bottle", "cup", "tetrapak", "soda can", "thermos"):
        meant = [m for m in matcher.match(query, vocabulary) if not m.is_weak]
        assert not {"object", "cylinder", "thing"} & set(labels(meant)), query
        assert "box" not in labels(meant) or "box" in query, query


@pytest.mark.model
def test_a_third_party_vocabulary_is_related_through_wordnet(
    matcher: MiniLMTextMatcher,
) -> None:
    # none but Bicycle in the table; an unreviewed label takes its first concrete sense
    vocabulary = ("scooter", "wagon", "tabby", "Bicycle")
    assert set(labels(matcher.match("vehicle", vocabulary))) >= {"wagon", "Bicycle"}
    assert labels(matcher.match("animal", vocabulary)) == ["tabby"]  # a tabby cat
    assert [(m.label, m.method) for m in matcher.match("cat", vocabulary)] == [("tabby", "hyponym")]
    # a label WordNet cannot place is a kind of its last words, and nothing else
    assert [(m.label, m.method) for m in matcher.match("blob", ("red blob",))] == [
        ("red blob", "hyponym")
    ]
    assert matcher.match("dog", ("hot dog",)) == ()  # WordNet knows a hot dog
    motorcycle = matcher.lookup("motorcycle", vocabulary)
    assert motorcycle.matches == ()
    assert "Bicycle" in labels(motorcycle.related)


@pytest.mark.model
def test_embedding_only_for_words_wordnet_does_not_know(matcher: MiniLMTextMatcher) -> None:
    found = matcher.lookup(EMBEDDING_ONLY, COCO80_LABELS)
    assert not found.known
    assert labels(found.matches) == ["cell phone"]
    match = found.matches[0]
    assert match.method == "embedding"
    assert matcher.params.similarity_threshold <= match.similarity < 1.0
    alternatives = match.alternatives
    assert 1 <= len(alternatives) <= 3 and "cell phone" not in [a for a, _ in alternatives]
    cosines = [c for _, c in alternatives]
    assert cosines == sorted(cosines, reverse=True) and cosines[0] <= match.similarity
    # a word WordNet knows never reaches the embedding, however alike the wording
    assert matcher.match("something to drink coffee from", VOCABULARY) == ()
    assert labels(matcher.match("motorcycle", VOCABULARY)) == ["Vehicle"]  # weak only


@pytest.mark.model
def test_embedding_refuses_siblings_it_cannot_tell_apart(matcher: MiniLMTextMatcher) -> None:
    found = matcher.lookup("ebike", COCO80_LABELS)  # motorcycle 0.46, bicycle 0.44
    assert found.matches == ()
    similar = {r.label: r for r in found.related}
    assert {"motorcycle", "bicycle"} <= set(similar)
    assert all(r.relation == "similar" and r.cosine is not None for r in similar.values())


@pytest.mark.model
def test_ranked_explains_a_miss(matcher: MiniLMTextMatcher) -> None:
    ranked = matcher.ranked("giraffe", VOCABULARY)
    assert [label for label, _ in ranked[:1]] == ["Cattle"]
    assert len(ranked) == len(VOCABULARY)
    assert ranked[0][1] < matcher.params.similarity_threshold


@pytest.mark.model
def test_threshold_is_respected(matcher: MiniLMTextMatcher, model_store: ModelStore) -> None:
    strict = MiniLMTextMatcher(MiniLMTextMatcherParams(similarity_threshold=0.99), model_store)
    assert matcher.match(EMBEDDING_ONLY, COCO80_LABELS)
    assert strict.match(EMBEDDING_ONLY, COCO80_LABELS) == ()
    assert labels(strict.match("mug", VOCABULARY)) == ["Mug", "Coffee cup"]  # lexical


@pytest.mark.model
def test_max_labels_caps_embedding_matches_only(
    matcher: MiniLMTextMatcher, model_store: ModelStore
) -> None:
    params = replace(matcher.params, max_labels=1)
    capped = MiniLMTextMatcher(params, model_store)
    assert len(capped.match("animal", COCO80_LABELS)) == 10  # every animal label stays
    assert labels(capped.match(EMBEDDING_ONLY, COCO80_LABELS)) == ["cell phone"]


@pytest.mark.model
def test_labels_keep_the_vocabulary_spelling(matcher: MiniLMTextMatcher) -> None:
    vocabulary = ("mug", "bottle", "box")  # no "Coffee cup": nothing else to add
    assert labels(matcher.match("The Mugs", vocabulary)) == ["mug"]
    assert labels(matcher.match("CUP", ("Mug", "CUP"))) == ["CUP", "Mug"]
    assert labels(matcher.match("cat", ("Cat", "cat"))) == ["Cat", "cat"]  # a fused vocabulary
    assert matcher.match("mug", ()) == ()


@pytest.mark.model
def test_embeddings_are_computed_only_for_unknown_words(
    model_store: ModelStore, monkeypatch: pytest.MonkeyPatch
) -> None:
    fresh = MiniLMTextMatcher(MiniLMTextMatcherParams(), model_store)
    encoded: list[int] = []
    original = fresh._encoder.encode

    def counting(texts: Sequence[str]) -> np.ndarray:
        encoded.append(len(texts))
        return original(texts)

    monkeypatch.setattr(fresh._encoder, "encode", counting)
    fresh.load()
    fresh.match("mug", VOCABULARY)
    fresh.match("motorcycle", VOCABULARY)
    assert encoded == [] and not fresh._encoder.loaded  # lexical answers load no encoder
    fresh.match("iphone", VOCABULARY)
    fresh.match("macbook", VOCABULARY)
    # one query each; the built-in labels' embeddings come from `models pull`
    assert encoded == [1, 1]
    fresh.match("iphone", (*VOCABULARY, "Smartwatch strap"))  # a label outside the pull
    assert encoded == [1, 1, 1]  # only that label is encoded (the query is remembered)


@pytest.mark.model
def test_the_pulled_label_embeddings_are_the_encoders_own(model_store: ModelStore) -> None:
    from vlaskills.perception.label_overrides import BUILTIN_LABELS
    from vlaskills.perception_plugins.text_matcher import (
        LABEL_TEMPLATE,
        SentenceEncoder,
        read_label_embeddings,
    )

    folder = model_store.require("all_minilm_l6_v2")
    pulled = read_label_embeddings(folder)
    assert set(pulled) == set(BUILTIN_LABELS)
    labels = ["coffee cup", "motorcycle", "cylinder"]
    live = SentenceEncoder(folder).encode([LABEL_TEMPLATE.format(label=x) for x in labels])
    for label, vector in zip(labels, live, strict=True):
        assert float(pulled[label] @ vector) > 0.9999


@pytest.mark.parametrize("query", ["", "   ", "\t\n"])
def test_blank_query_is_misuse(tmp_path: Path, query: str) -> None:
    matcher = MiniLMTextMatcher(MiniLMTextMatcherParams(), tmp_path)  # checked before loading
    with pytest.raises(ValueError, match="query"):
        matcher.match(query, VOCABULARY)


def test_is_a_text_matcher_and_loads_lazily(tmp_path: Path) -> None:
    matcher = MiniLMTextMatcher(MiniLMTextMatcherParams(), tmp_path / "absent")
    assert isinstance(matcher, TextMatcher)
    with pytest.raises(ModelMissingError, match="vlaskills models pull wordnet_lexicon"):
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


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("similarity_threshold", 1.5),
        ("max_labels", 0),
        ("margin", -0.1),
        ("model", ""),
        ("lexicon", ""),
    ],
)
def test_params_reject_nonsense(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        MiniLMTextMatcherParams(**{field: value})  # type: ignore[arg-type]
