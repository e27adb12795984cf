"""FindObject's misses on real photos: hints never steer toward a different object.

Hints are data (vlaskills.hints): "relax the threshold" (retry_with) only for a
label the query means, and as a recovery only when two detector members saw
it; substitutes are change_query hints of kind substitute, ordered by meaning,
always in view; weak (more general) labels are verify_candidate recoveries;
"bike" with a bicycle and a motorcycle in view is AMBIGUOUS with clarify hints.
"""

import json

import pytest
from skimage import data

from vlaskills.config import load_config
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.hints import HintAction, HintKind
from vlaskills.runtime import Perception
from vlaskills.skills.find_object import FindResult, find_object
from vlaskills.types import Frame

pytestmark = pytest.mark.model

# The tiled second look (zoom) is off: these tests pin what one full-frame pass sees.
FULL_FRAME = ["zoom.enabled=false"]


@pytest.fixture(scope="module")
def chelsea() -> Frame:
    return Frame(rgb=data.chelsea())  # a cat: the SSD sees Cat 0.85 and nothing else


@pytest.fixture(scope="module")
def ssd(model_store):
    """The Open Images SSD alone (on chelsea: Cat 0.85; on coffee: Coffee cup 0.55, Mug...)."""
    config = load_config(overrides=["detector.backend=mobilenet_ssd", *FULL_FRAME])
    return Perception(config, models=model_store)


@pytest.fixture(scope="module")
def nanodet(model_store):
    """A COCO-80 detector (on the coffee photo: cup 0.53, toilet, dining table, carrot,
    wine glass 0.21, bottle 0.18)."""
    config = load_config(overrides=["detector.backend=nanodet", *FULL_FRAME])
    return Perception(config, models=model_store)


@pytest.fixture(scope="module")
def strict_nanodet(model_store):
    config = load_config(
        overrides=["detector.backend=nanodet", "detection.score_threshold=0.9", *FULL_FRAME]
    )
    return Perception(config, models=model_store)


def _failure(outcome, code: FailureCode) -> SkillFailure:
    assert isinstance(outcome, SkillFailure), outcome
    assert outcome.code is code, (outcome.code, outcome.message, outcome.hints)
    return outcome


def _named(hints) -> set[str]:
    """Every label a hint's args name: a query to change to, a candidate to confirm."""
    names = set()
    for hint in hints:
        if hint.action is HintAction.CHANGE_QUERY:
            names.add(hint.args["query"])
        if hint.action is HintAction.VERIFY_CANDIDATE:
            names.add(hint.args["label"].lower())
    return names


def _substitutes(failure: SkillFailure) -> list[str]:
    return [h.args["query"] for h in failure.hints if h.kind is HintKind.SUBSTITUTE]


def _relax(failure: SkillFailure):
    return [h for h in failure.hints if h.action is HintAction.RETRY_WITH]


def _in_view(failure: SkillFailure) -> set[str]:
    rows = [
        *failure.evidence.get("candidates", []),
        *failure.evidence.get("weak_candidates", []),
        *failure.evidence.get("substitutes", []),
    ]
    return {str(c["label"]).lower() for c in rows}


def _assert_hints_name_only_what_is_in_view(failure: SkillFailure, query: str) -> None:
    assert _named(failure.hints) - {query} <= _in_view(failure), failure.hints
    for hint in failure.hints:  # each hint is data, its text a sentence without CLI syntax
        assert hint.text and "--set" not in hint.text and "try query" not in hint.text


def test_a_different_animal_is_a_marked_substitute_never_a_match(ssd, chelsea):
    failure = _failure(find_object(ssd, chelsea, "dog"), FailureCode.NOT_FOUND)
    first = failure.hints[0]
    assert (first.action, first.kind, dict(first.args)) == (
        HintAction.CHANGE_QUERY,
        HintKind.SUBSTITUTE,
        {"query": "cat"},
    )
    assert "a different object than 'dog'" in first.text
    assert not _relax(failure)
    assert not any(
        h.kind is HintKind.RECOVERY and h.action is HintAction.CHANGE_QUERY for h in failure.hints
    )
    _assert_hints_name_only_what_is_in_view(failure, "dog")


def test_a_more_general_label_is_a_candidate_to_confirm(ssd, model_store, chelsea):
    failure = _failure(find_object(ssd, chelsea, "kitten"), FailureCode.NOT_FOUND)
    (weak,) = failure.evidence["weak_candidates"]
    assert weak["label"] == "Cat" and weak["needs_confirmation"] is True
    confirm = failure.hints[0]
    assert (confirm.action, confirm.kind) == (HintAction.VERIFY_CANDIDATE, HintKind.RECOVERY)
    assert confirm.args["description"] == "kitten" and confirm.args["label"] == "Cat"
    assert confirm.args["box"] == weak["bbox"]
    assert "cat" not in _substitutes(failure)  # a more general label is no substitute
    assert "needs confirmation" in failure.message
    labels = {row["label"]: row for row in failure.evidence["labels"]}
    assert labels["Cat"]["method"] == "hypernym" and labels["Cat"]["needs_confirmation"]
    _assert_hints_name_only_what_is_in_view(failure, "kitten")
    # a weak candidate below a strict threshold is no reason to relax it
    config = load_config(
        overrides=["detector.backend=mobilenet_ssd", "detection.score_threshold=0.9", *FULL_FRAME]
    )
    strict = Perception(config, models=model_store)
    failure = _failure(find_object(strict, chelsea, "kitten"), FailureCode.NOT_FOUND)
    assert not _relax(failure) and not any("threshold" in h.text for h in failure.hints)


def test_a_kind_of_the_query_is_found(ssd, chelsea):
    result = find_object(ssd, chelsea, "animal")
    assert isinstance(result, FindResult) and result.target.label == "Cat"
    assert {m.label: m.method for m in result.label_matches}["Cat"] == "hyponym"


def test_substitutes_are_ordered_by_meaning_not_score(nanodet, coffee):
    failure = _failure(find_object(nanodet, coffee, "bowl"), FailureCode.NOT_FOUND)
    # cup (3 steps from bowl) and wine glass (4) are related; toilet is not, and it
    # outscores the wine glass (0.32 against 0.21): the order is by meaning, not by score
    assert _substitutes(failure) == ["cup", "wine glass", "toilet"]
    assert all(
        "a different object than 'bowl'" in h.text
        for h in failure.hints
        if h.kind is HintKind.SUBSTITUTE
    )
    assert not _relax(failure)
    _assert_hints_name_only_what_is_in_view(failure, "bowl")


def test_relax_the_threshold_only_for_a_label_the_query_means(strict_nanodet, coffee):
    low = _failure(find_object(strict_nanodet, coffee, "mug"), FailureCode.LOW_CONFIDENCE)
    assert low.evidence["candidates"][0]["label"] == "cup"  # a COCO cup box holds mugs
    # one detector alone is no independent support: relaxing is advice, not a recovery
    assert not _relax(low)
    assert low.evidence["candidates"][0]["seen_by_members"] == ["nanodet"]
    assert any(h.action is HintAction.ADVICE and "threshold" in h.text for h in low.hints)
    verify = next(h for h in low.hints if h.action is HintAction.VERIFY_CANDIDATE)
    assert verify.kind is HintKind.RECOVERY and verify.args["description"] == "mug"
    # the cup is there below the threshold too, but a cup is not a bowl
    miss = _failure(find_object(strict_nanodet, coffee, "bowl"), FailureCode.NOT_FOUND)
    assert not _relax(miss) and not any("threshold" in h.text for h in miss.hints)
    assert "cup" in _substitutes(miss)


def test_relax_is_a_recovery_when_two_members_see_the_candidate(perception, coffee, astronaut):
    """The fused default: the coffee cup is seen by NanoDet and the SSD (0.37 and 0.53), so
    at a strict threshold relaxing is a recovery; the astronaut photo's "bottle" (the
    shuttle) is seen by the SSD alone (0.17), so relaxing is only advice."""
    strict = perception.derive(load_config(overrides=["detection.score_threshold=0.7"]))
    low = _failure(find_object(strict, coffee, "cup"), FailureCode.LOW_CONFIDENCE)
    (relax,) = _relax(low)
    assert relax.kind is HintKind.RECOVERY
    threshold = relax.args["set"]["detection.score_threshold"]
    assert 0.15 <= threshold < low.evidence["candidates"][0]["score"]
    assert low.evidence["candidates"][0]["seen_by_members"] == ["mobilenet_ssd", "nanodet"]
    relaxed = strict.derive(load_config(overrides=[f"detection.score_threshold={threshold}"]))
    found = find_object(relaxed, coffee, "cup")
    assert isinstance(found, FindResult) and found.target.label == "cup"
    bottle = _failure(find_object(perception, astronaut, "bottle"), FailureCode.LOW_CONFIDENCE)
    assert not _relax(bottle)
    assert bottle.evidence["candidates"][0]["seen_by_members"] == ["mobilenet_ssd"]


def test_an_unknown_label_never_lists_the_vocabulary(ssd, coffee):
    failure = _failure(find_object(ssd, coffee, "teacup"), FailureCode.NOT_FOUND)
    assert "Mug" in failure.evidence["vocabulary"]  # evidence, not a hint
    assert _substitutes(failure)[0] == "coffee cup"
    _assert_hints_name_only_what_is_in_view(failure, "teacup")


def test_the_motorcycle_is_never_a_bicycle(nanodet, motorcycle):
    result = find_object(nanodet, motorcycle, "the motorcycle")
    assert isinstance(result, FindResult) and result.target.label == "motorcycle"
    assert "bicycle" not in {m.label for m in result.label_matches}
    assert {c.label for c in result.candidates} == {"motorcycle"}


@pytest.fixture(scope="module")
def bikes(tmp_path_factory, model_store):
    """Labelled boxes on the Middlebury garage: the motorcycle and a bicycle behind it."""
    path = tmp_path_factory.mktemp("bikes") / "boxes.json"
    rows = [
        {"label": "motorcycle", "bbox": [92, 73, 594, 435], "score": 0.9},
        {"label": "bicycle", "bbox": [18, 107, 185, 296], "score": 0.8},
        {"label": "chair", "bbox": [38, 182, 123, 296], "score": 0.7},
    ]
    path.write_text(json.dumps({"boxes": rows}))
    config = load_config(
        overrides=["detector.backend=annotations", f"detector.annotations.path={path}"]
    )
    return Perception(config, models=model_store)


def test_bike_with_both_meanings_in_view_is_ambiguous(bikes, motorcycle):
    failure = _failure(find_object(bikes, motorcycle, "the bike"), FailureCode.AMBIGUOUS)
    assert failure.evidence["meanings"] == [["motorcycle"], ["bicycle"]]
    assert {c["label"]: c["sense"] for c in failure.evidence["candidates"]} == {
        "motorcycle": 1,
        "bicycle": 2,
    }
    assert [(h.action, h.kind, h.args["query"]) for h in failure.hints] == [
        (HintAction.CHANGE_QUERY, HintKind.CLARIFY, "motorcycle"),
        (HintAction.CHANGE_QUERY, HintKind.CLARIFY, "bicycle"),
    ]
    _assert_hints_name_only_what_is_in_view(failure, "the bike")
    # each meaning by name is found, and is never the other
    for query in ("motorcycle", "bicycle"):
        result = find_object(bikes, motorcycle, query)
        assert isinstance(result, FindResult) and result.target.label == query
    # "motorbike" means only one of them
    result = find_object(bikes, motorcycle, "motorbike")
    assert isinstance(result, FindResult) and result.target.label == "motorcycle"


def test_the_fused_default_detector_keeps_vehicle_weak(perception, motorcycle):
    """The default detector fuses NanoDet (COCO) and the SSD (Open Images): "vehicle" and
    "motorcycle" share one vocabulary, and only one of them is the motorcycle's name."""
    result = find_object(perception, motorcycle, "the motorcycle")
    assert isinstance(result, FindResult) and result.target.label == "motorcycle"
    methods = {m.label: m.method for m in result.label_matches}
    assert methods["motorcycle"] == "exact"
    assert "bicycle" not in methods
    assert all(m.is_weak for m in result.label_matches if m.label != "motorcycle")


def test_the_x_among_several_gets_clarify_hints_never_a_recovery(tmp_path, model_store, coffee):
    """Two cups scoring alike: "the cup" is AMBIGUOUS; each hint narrows to cups, and the
    planner must say which (clarify), so a recovery-only planner stops here."""
    path = tmp_path / "boxes.json"
    rows = [
        {"label": "cup", "bbox": [10, 10, 200, 200], "score": 0.8},
        {"label": "cup", "bbox": [380, 150, 590, 390], "score": 0.78},
    ]
    path.write_text(json.dumps({"boxes": rows}))
    config = load_config(
        overrides=["detector.backend=annotations", f"detector.annotations.path={path}"]
    )
    failure = _failure(
        find_object(Perception(config, models=model_store), coffee, "the cup"),
        FailureCode.AMBIGUOUS,
    )
    assert [(h.action, h.kind) for h in failure.hints] == [
        (HintAction.CHANGE_QUERY, HintKind.CLARIFY)
    ] * 3
    assert [h.args["query"] for h in failure.hints] == [
        "the cup on the left",
        "the nearest cup",
        "any cup",
    ]
