"""VerifyObject passes only what it checked: colours by the verifier, nouns by re-detection."""

import pytest

from vlaskills.config import load_config
from vlaskills.failures import FailureCode, InputError, SkillFailure
from vlaskills.hints import HintAction, HintKind
from vlaskills.runtime import Perception
from vlaskills.skills.find_object import find_object
from vlaskills.skills.registry import VerifiedObject, object_in_box, run_skill
from vlaskills.skills.results import FindResult
from vlaskills.skills.verify_object import (
    CONFIRMING_METHODS,
    Verification,
    object_description,
    verify_object,
)
from vlaskills.types import Frame

pytestmark = pytest.mark.model

COFFEE_CUP = [178, 18, 418, 305]
CHELSEA_CAT = [3, 1, 423, 300]
CORNER = [0, 0, 10, 10]  # wooden table top: no object at all
# hand label 10 of the native 741x500 Middlebury frame (a bicycle), scaled to 640x480
MIDDLEBURY_BICYCLE = [0, 108 * 0.96, 138 * 640 / 741, 229 * 0.96]
# hand label 5 (the yellow bottle on the shelf), scaled the same way
MIDDLEBURY_YELLOW_BOTTLE = [402, 52, 419, 92]  # hand label 5, native 741x500


@pytest.fixture(scope="module")
def chelsea() -> Frame:
    from skimage import data

    return Frame(rgb=data.chelsea())


def _verify(perception, frame, description, box=None):
    args = {"description": description, **({"box": box} if box else {})}
    return run_skill("verify_object", perception, frame, args)


@pytest.mark.parametrize(
    ("description", "box", "code"),
    [
        ("blue xylophone", CORNER, FailureCode.VERIFICATION_FAILED),  # blue fails, 0 margin
        ("xylophone", CORNER, FailureCode.BACKEND_UNAVAILABLE),  # no label means it
        ("giraffe", CORNER, FailureCode.VERIFICATION_FAILED),  # a COCO label: none re-detected
        ("cup", CORNER, FailureCode.VERIFICATION_FAILED),  # re-detection sees no cup there
        ("blue cup", COFFEE_CUP, FailureCode.VERIFICATION_FAILED),  # the colour check fails
        ("blue cup", None, FailureCode.VERIFICATION_FAILED),
        ("ceramic cup", None, FailureCode.BACKEND_UNAVAILABLE),  # 'ceramic': nothing checks it
        ("the red cup on the left", None, FailureCode.BACKEND_UNAVAILABLE),  # a selector
    ],
)
def test_a_description_not_checked_in_full_never_passes(perception, coffee, description, box, code):
    outcome = _verify(perception, coffee, description, box)
    assert isinstance(outcome, SkillFailure), outcome
    assert outcome.code is code, outcome.message
    assert outcome.evidence["target"]["bbox"]


def test_unchecked_words_are_named_and_what_held_is_evidence(perception, coffee):
    xylophone = _verify(perception, coffee, "blue xylophone", CORNER)
    assert any("xylophone" in word for word in xylophone.evidence["unchecked"])
    assert [c["words"] for c in xylophone.evidence["checks"]] == ["blue"]
    ceramic = _verify(perception, coffee, "ceramic cup")
    assert "'ceramic'" in ceramic.message and "'cup' held" in ceramic.message
    assert [c["words"] for c in ceramic.evidence["checks"]] == ["cup"]
    assert ceramic.evidence["checks"][0]["passed"] is True
    assert any(
        h.action is HintAction.ENABLE_BACKEND
        and h.args == {"role": "verifier", "backend": "clip_onnx"}
        for h in ceramic.hints
    )
    left = _verify(perception, coffee, "the red cup on the left")
    assert "position 'left'" in left.message


def test_red_cup_passes_both_checks_with_their_scores(perception, coffee):
    for box in (None, COFFEE_CUP):
        outcome = _verify(perception, coffee, "red cup", box)
        assert isinstance(outcome, VerifiedObject), outcome
        v = outcome.verification
        assert v.passed and v.margin >= perception.config.verification.min_margin
        assert [c.words for c in v.checks] == ["red", "cup"]
        colour, category = v.checks
        assert colour.verifier == "color" and colour.against == "orange cup"
        assert category.verifier == "fusion re-detection"
        scores = dict(v.scores)
        assert scores["red cup"] > scores["blue cup"]
        assert scores["cup (re-detected)"] > 0.5  # measured 0.59 (found), 0.68 (box)
        assert category.against != "cup" and scores["cup (re-detected)"] == max(
            p for label, p in v.scores if label.endswith("(re-detected)")
        )


@pytest.mark.parametrize(
    ("frame", "box", "description", "passed"),
    [
        ("coffee", COFFEE_CUP, "mug", True),  # Open Images Mug is the harmonised "cup"
        ("coffee", COFFEE_CUP, "the coffee cup", True),
        ("coffee", COFFEE_CUP, "cat", False),
        ("chelsea", CHELSEA_CAT, "cat", True),
        ("chelsea", CHELSEA_CAT, "the cat", True),
        ("chelsea", CHELSEA_CAT, "dog", False),
    ],
)
def test_the_noun_is_checked_by_re_detection_on_the_crop(
    perception, coffee, chelsea, frame, box, description, passed
):
    image = {"coffee": coffee, "chelsea": chelsea}[frame]
    outcome = _verify(perception, image, description, box)
    assert isinstance(outcome, VerifiedObject) is passed, outcome
    if passed:
        (check,) = outcome.verification.checks
        assert check.words == description.removeprefix("the ")
        assert check.probability >= check.margin >= perception.config.verification.min_margin
        return
    assert outcome.code is FailureCode.VERIFICATION_FAILED
    check = outcome.evidence["checks"][0]
    assert (
        check["passed"] is False and check["against"] == {"coffee": "cup", "chelsea": "cat"}[frame]
    )
    # another label is another object: never hinted, not even as a substitute
    assert not any(check["against"].lower() in hint.text for hint in outcome.hints)
    assert all(h.kind is HintKind.RECOVERY for h in outcome.hints)


def test_a_relaxed_find_of_another_object_fails_verification(model_store, motorcycle):
    """Middlebury: at 0.1 the fused detector calls part of the bicycle by the wall a person
    (0.11); a second look on the crop sees a bicycle, not a person: the old verifier passed
    it on its label. The bicycle itself, found the same way, is confirmed."""
    relaxed = Perception(
        load_config(
            overrides=["detection.score_threshold=0.1", "detection.evidence_threshold=0.05"]
        ),
        models=model_store,
    )
    found = find_object(relaxed, motorcycle, "person")
    assert found.target.label == "person" and found.target.score < 0.3
    x1, y1, x2, y2 = found.target.bbox
    bx1, by1, bx2, by2 = MIDDLEBURY_BICYCLE
    assert bx1 <= (x1 + x2) / 2 <= bx2 and by1 <= (y1 + y2) / 2 <= by2  # on the bicycle
    verdict = verify_object(relaxed, motorcycle, found.target, "person")
    assert isinstance(verdict, SkillFailure) and verdict.code is FailureCode.VERIFICATION_FAILED
    assert verdict.evidence["checks"][0]["against"] == "bicycle"
    bicycle = find_object(relaxed, motorcycle, "bicycle")
    assert bicycle.target.label == "bicycle"
    # the real bicycle, seen only at 0.11, is not confirmed either: too faint to beat what
    # else the crop holds by the margin, so a relaxed find is never a confirmed grasp target
    verdict = verify_object(relaxed, motorcycle, bicycle.target, "bicycle")
    assert isinstance(verdict, SkillFailure) and verdict.code is FailureCode.VERIFICATION_FAILED


def test_the_yellow_bottle_found_at_the_default_threshold_is_verified(model_store, middlebury):
    perception = Perception(load_config(), models=model_store)
    found = find_object(perception, middlebury, "the yellow bottle")
    assert isinstance(found, FindResult) and found.target.label == "bottle", found
    x1, y1, x2, y2 = found.target.bbox
    assert MIDDLEBURY_YELLOW_BOTTLE[0] <= (x1 + x2) / 2 <= MIDDLEBURY_YELLOW_BOTTLE[2]
    assert MIDDLEBURY_YELLOW_BOTTLE[1] <= (y1 + y2) / 2 <= MIDDLEBURY_YELLOW_BOTTLE[3]
    verdict = verify_object(perception, middlebury, found.target, "yellow bottle")
    assert isinstance(verdict, Verification), verdict.message


def test_a_merely_similar_label_does_not_confirm_a_noun(perception, chelsea):
    matches = perception.text_matcher.match("kitten", perception.detector.vocabulary)
    if any(m.method in CONFIRMING_METHODS for m in matches):
        pytest.skip("the text matcher now reads 'kitten' as a Cat")
    outcome = _verify(perception, chelsea, "kitten", CHELSEA_CAT)
    assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.BACKEND_UNAVAILABLE
    assert "kitten" in outcome.message


def test_alternatives_equal_to_the_description_are_invalid_not_a_crash(perception, chelsea):
    target = find_object(perception, chelsea, "cat").target
    for alternatives in (["the cat"], ["cat", " cat "], ["red cat"]):
        description = alternatives[0]
        outcome = verify_object(perception, chelsea, target, description, alternatives)
        assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.INVALID_INPUT
        assert "differ" in outcome.message
    # a copy of the description among real alternatives is dropped; the rest are scored
    outcome = verify_object(perception, chelsea, target, "brown cat", ["white cat", "brown cat"])
    assert isinstance(outcome, Verification), outcome
    assert [p for p, _ in outcome.checks[0].scores] == ["brown cat", "white cat"]


def test_one_score_has_no_alternative(perception, chelsea):
    outcome = _verify(perception, chelsea, "the cat")
    v = outcome.verification
    assert v.scores == (("cat (re-detected)", v.scores[0][1]),) and v.best_alternative is None


@pytest.mark.parametrize(
    "box",
    [[1000, 1000, 1200, 1300], [-50, -50, -1, -1], [0, 0, float("inf"), 10], [10, 10, 5, 20]],
)
def test_a_box_outside_the_image_is_invalid_input(perception, coffee, box):
    with pytest.raises(InputError) as error:
        _verify(perception, coffee, "red cup", box)
    assert error.value.to_failure().code is FailureCode.INVALID_INPUT


def test_a_box_is_a_place_not_a_label(perception, coffee):
    target = object_in_box(perception, coffee, tuple(CORNER), "blue giraffe")
    assert target.label != "blue giraffe" and target.query == "blue giraffe"


@pytest.mark.parametrize("description", ["the", "\x01\x02\x03", "mug\x00", " ", "the red one"])
def test_a_description_without_a_noun_is_invalid(perception, coffee, description):
    with pytest.raises(InputError):
        _verify(perception, coffee, description, COFFEE_CUP)
    target = object_in_box(perception, coffee, tuple(COFFEE_CUP), "cup")
    outcome = verify_object(perception, coffee, target, description)
    assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.INVALID_INPUT


@pytest.mark.parametrize(
    ("query", "described"),
    [
        ("the red mug on the left", "red mug"),
        ("grasp the second box from the right", "box"),
        ("mug", "mug"),
        ("any red object", "red object"),
    ],
)
def test_object_description_keeps_what_one_object_can_be_checked_for(query, described):
    assert object_description(query) == described
