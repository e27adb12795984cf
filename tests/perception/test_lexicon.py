"""The WordNet reader and the pulled relation table, on the real WordNet 3.1 files."""

from __future__ import annotations

import json
import random
import shutil
import time
from pathlib import Path

import pytest

from vlaskills.failures import ModelMissingError
from vlaskills.models import ModelStore
from vlaskills.perception import label_overrides as overrides
from vlaskills.perception.lexicon import (
    TABLE,
    Lexicon,
    Relation,
    label_spec,
    open_wordnet,
    relate,
)
from vlaskills.perception.wordnet import IRREGULAR_PLURALS, WordNet, base_forms, lemma_key


@pytest.fixture(scope="module")
def folder(model_store: ModelStore) -> Path:
    return model_store.require("wordnet_lexicon")


@pytest.fixture(scope="module")
def wordnet(folder: Path) -> WordNet:
    return open_wordnet(folder)


@pytest.fixture(scope="module")
def lexicon(folder: Path) -> Lexicon:
    lexicon = Lexicon(folder)
    lexicon.load()
    return lexicon


def test_reader_reads_senses_lemmas_and_hypernyms(wordnet: WordNet) -> None:
    motorcycle, bicycle = wordnet.senses("bike")  # WordNet's order: most frequent first
    assert "motorcycle" in wordnet.synsets[motorcycle].lemmas
    assert "bicycle" in wordnet.synsets[bicycle].lemmas
    assert wordnet.sense("bicycle.n.01") == bicycle
    wheeled = wordnet.sense("wheeled_vehicle.n.01")
    assert wheeled in wordnet.synsets[bicycle].hypernyms
    assert wordnet.ancestors(bicycle)[wheeled] == 1
    # an instance pointer (@i) is a hypernym too: Einstein is a physicist
    einstein = wordnet.synsets[wordnet.sense("einstein.n.01")]
    assert wordnet.sense("physicist.n.01") in einstein.hypernyms
    assert wordnet.depth(wordnet.sense("entity.n.01")) == 0
    assert len(wordnet.index) > 100_000
    # the reviewed drop: a wheeled vehicle is no container (the bare reader keeps the edge)
    container = wordnet.sense("container.n.01")
    assert container not in wordnet.ancestors(wheeled)
    assert container in WordNet(wordnet.folder).ancestors(wheeled)


def test_every_reviewed_synset_resolves(wordnet: WordNet) -> None:
    names = [n for group in overrides.LABEL_SYNSETS.values() for n in group]
    names += [n for group in overrides.LABEL_PARENTS.values() for n in group]
    names += [n for edge in overrides.EXTRA_HYPERNYMS + overrides.DROPPED_HYPERNYMS for n in edge]
    for name in names:
        assert wordnet.sense(name) in wordnet.synsets, name
    # every built-in label is reviewed: none is left to a guess
    reviewed = set(overrides.LABEL_SYNSETS) | set(overrides.LABEL_PARENTS)
    assert set(overrides.BUILTIN_LABELS) == reviewed
    with pytest.raises(ValueError, match=r"lemma\.n\.NN"):
        wordnet.sense("bike.n.07")


@pytest.mark.parametrize(
    ("word", "expected"),
    [
        ("mice", "mouse"),
        ("boxes", "box"),
        ("knives", "knife"),
        ("glasses", "glasses"),  # spectacles: a lemma of its own comes first
        ("coffee_cups", "coffee_cup"),
        ("wine_glasses", None),  # WordNet spells it "wineglass"
        ("people", "people"),
        ("buses", "bus"),
        ("cell_phones", None),  # not a WordNet lemma at all
    ],
)
def test_base_forms(wordnet: WordNet, word: str, expected: str | None) -> None:
    forms = base_forms(word, wordnet.index)
    assert (forms[0] if forms else None) == expected


def test_the_table_loads_well_under_100_ms(folder: Path) -> None:
    best = min(_load_seconds(folder) for _ in range(3))
    assert best < 0.1, f"{best * 1000:.0f} ms"


def _load_seconds(folder: Path) -> float:
    start = time.perf_counter()
    Lexicon(folder).load()
    return time.perf_counter() - start


def test_the_table_agrees_with_wordnet_itself(lexicon: Lexicon, wordnet: WordNet) -> None:
    """The pulled table and the on-demand path (third-party labels) give the same answers."""
    words = sorted(lexicon._words)
    sample = [*random.Random(7).sample(words, 150), "bike", "mug", "animal", "motorbike"]
    labels = list(overrides.BUILTIN_LABELS)
    for word in sample:
        table = {(r.label, r.relation, r.sense) for r in lexicon.relations(word, labels)}
        live = set()
        source = word if word in wordnet.index else IRREGULAR_PLURALS[word]
        for label in labels:
            found = relate(wordnet, source, label, label_spec(wordnet, label))
            if found is not None:
                live.add((label, found.relation, found.sense))
        assert table == live, word


def test_label_relations_are_consistent_both_ways(lexicon: Lexicon) -> None:
    inverse = {Relation.HYPONYM: Relation.HYPERNYM, Relation.HYPERNYM: Relation.HYPONYM}
    for a in overrides.BUILTIN_LABELS:
        for b in overrides.BUILTIN_LABELS:
            forward = lexicon.label_relation(a, b)
            if forward in inverse:
                assert lexicon.label_relation(b, a) is inverse[forward], (a, b)
    assert lexicon.label_relation("mug", "cup") is Relation.SAME  # a COCO cup box holds mugs
    assert lexicon.label_relation("tv", "computer monitor") is Relation.RELATED
    assert lexicon.label_relation("motorcycle", "bicycle") is Relation.RELATED
    # WordNet files wheeled vehicles under container too; the review drops that edge
    assert lexicon.label_relation("bicycle", "cup") is None


def test_reviewed_overrides_win(lexicon: Lexicon) -> None:
    coco = list(overrides.COCO80_LABELS)
    hot_dog = [r for r in lexicon.relations("dog", coco) if r.label == "hot dog"]
    assert hot_dog == []  # WordNet: "dog" sense 5 is a frankfurter
    (mouse,) = [
        r for r in lexicon.relations(lexicon.lemma("mice") or "", coco) if r.label == "mouse"
    ]
    assert mouse.relation is Relation.SAME and mouse.sense == 4  # the computer mouse
    assert lexicon.lemma("motorbikes") == "motorbike"
    assert lemma_key("Cell  Phone") == "cell_phone"


def test_a_rare_sense_does_not_match(lexicon: Lexicon) -> None:
    """ "machine" (sense 6 of 6: a car) and "wheel" (7: a bicycle) name other things first."""
    for word, label in (("machine", "car"), ("wheel", "bicycle"), ("can", "toilet")):
        relations = {r.label: r.relation for r in lexicon.relations(word, [label])}
        assert label not in relations or not relations[label].is_match, word


def test_a_table_from_another_review_is_refused(folder: Path, tmp_path: Path) -> None:
    table = json.loads((folder / TABLE).read_text())
    table["review"] = "0" * 16
    (tmp_path / TABLE).write_text(json.dumps(table))
    for name in ("index.noun", "data.noun"):
        shutil.copy(folder / name, tmp_path / name)
    with pytest.raises(ModelMissingError, match="pull wordnet_lexicon --force"):
        Lexicon(tmp_path).load()


def test_a_stale_table_is_rebuilt_by_a_plain_pull(folder: Path, tmp_path: Path) -> None:
    """review.txt's pinned hash follows the rules and the review: an old table is not ready."""
    from vlaskills.models import ModelStatus

    copy = tmp_path / "wordnet_lexicon"
    shutil.copytree(folder, copy)
    store = ModelStore(tmp_path)
    assert store.status("wordnet_lexicon") is ModelStatus.READY
    (copy / "review.txt").write_text("0" * 16)  # what an edit of label_overrides.py amounts to
    assert store.status("wordnet_lexicon") is ModelStatus.CORRUPT  # so `models pull` rebuilds
