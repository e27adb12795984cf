"""FindObject's misses on real photos: hints never steer toward a different object.

"relax the threshold" only for a label the query means; substitutes are marked
as different objects, ordered by meaning, and always in view; weak (more
general) labels are candidates to confirm; "bike" with a bicycle and a
motorcycle in view is AMBIGUOUS.
"""

import json
import re

import pytest
from skimage import data

from vlaskills.config import load_config
from vlaskills.failures import FailureCode, SkillFailure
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
    """Every label a hint names in quotes, other than in "a different object than 'X'"."""
    names = set()
    for hint in hints:
        hint = re.sub(r"than '[^']*'", "", hint)
        hint = re.sub(r"^(confirm|substitute|clarify): ", "", hint)
        names |= set(re.findall(r"'([^']+)'", hint))
    return names


def _in_view(failure: SkillFailure) -> set[str]:
    rows = [
        *failure.evidence.get("candidates", []),
        *failure.evidence.get("weak_candidates", []),
        *failure.evidence.get("substitutes", []),
    ]
    return {str(c["label"]).lower() for c in rows}


def _assert_hints_name_only_what_is_in_view(failure: SkillFailure, query: str) -> None:
    assert _named(failure.hints) - {query} <= _in_view(failure), failure.hints
    assert not any("use one of the detector's labels" in h for h in failure.hints)


def test_a_different_animal_is_a_marked_substitute_never_a_match(ssd, chelsea):
    failure = _failure(find_object(ssd, chelsea, "dog"), FailureCode.NOT_FOUND)
    assert "substitute: 'cat' is in view (a different object than 'dog')" in failure.hints[0]
    assert not any("threshold" in h for h in failure.hints)
    _assert_hints_name_only_what_is_in_view(failure, "dog")


def test_a_more_general_label_is_a_candidate_to_confirm(ssd, model_store, chelsea):
    failure = _failure(find_object(ssd, chelsea, "kitten"), FailureCode.NOT_FOUND)
    (weak,) = failure.evidence["weak_candidates"]
    assert weak["label"] == "Cat" and weak["needs_confirmation"] is True
    assert failure.hints[0].startswith("confirm: 'cat' is in view and is more general")
    assert "verify_object" in failure.hints[0]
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
    assert not any("threshold" in h for h in failure.hints)


def test_a_kind_of_the_query_is_found(ssd, chelsea):
    result = find_object(ssd, chelsea, "animal")
    assert isinstance(result, FindResult) and result.target.label == "Cat"
    assert {m.label: m.method for m in result.label_matches}["Cat"] == "hyponym"


def test_substitutes_are_ordered_by_meaning_not_score(nanodet, coffee):
    failure = _failure(find_object(nanodet, coffee, "bowl"), FailureCode.NOT_FOUND)
    substitutes = [h for h in failure.hints if h.startswith("substitute:")]
    names = [re.findall(r"'([^']+)'", h)[0] for h in substitutes]
    # cup (3 steps from bowl) and wine glass (4) are related; toilet is not, and it
    # outscores the wine glass (0.32 against 0.21): the order is by meaning, not by score
    assert names == ["cup", "wine glass", "toilet"]
    assert all("a different object than 'bowl'" in h for h in substitutes)
    assert not any("threshold" in h for h in failure.hints)
    _assert_hints_name_only_what_is_in_view(failure, "bowl")


def test_relax_the_threshold_only_for_a_label_the_query_means(strict_nanodet, coffee):
    low = _failure(find_object(strict_nanodet, coffee, "mug"), FailureCode.LOW_CONFIDENCE)
    assert low.evidence["candidates"][0]["label"] == "cup"  # a COCO cup box holds mugs
    assert any(h.startswith("recover: relax the threshold") for h in low.hints)
    # the cup is there below the threshold too, but a cup is not a bowl
    miss = _failure(find_object(strict_nanodet, coffee, "bowl"), FailureCode.NOT_FOUND)
    assert not any("threshold" in h for h in miss.hints)
    assert any(h.startswith("substitute: 'cup'") for h in miss.hints)


def test_an_unknown_label_never_lists_the_vocabulary(ssd, coffee):
    failure = _failure(find_object(ssd, coffee, "teacup"), FailureCode.NOT_FOUND)
    assert "Mug" in failure.evidence["vocabulary"]  # evidence, not a hint
    assert failure.hints[0].startswith("substitute: 'coffee cup' is in view")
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
    assert [h.split("'")[1] for h in failure.hints] == ["motorcycle", "bicycle"]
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
