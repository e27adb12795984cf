"""FindObject on real photos and a real RGB-D frame, through the default CPU backends."""

import numpy as np
import pytest

from vlaskills.config import load_config
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.hints import HintAction, HintKind
from vlaskills.perception.boxes import box_iou
from vlaskills.runtime import Perception
from vlaskills.skills.find_object import FindResult, find_object
from vlaskills.timing import RunContext
from vlaskills.types import Frame

COFFEE_CUP = [178, 18, 418, 305]  # hand-labelled: the cup from rim to handle

pytestmark = pytest.mark.model


def _found(outcome) -> FindResult:
    assert isinstance(outcome, FindResult), outcome
    return outcome


def test_coffee_cup_is_found_segmented_and_timed(perception, coffee):
    timings = RunContext()
    # uncached: an earlier test's find on this frame would leave no model stage to report
    result = _found(find_object(perception.uncached(), coffee, "coffee cup", context=timings))
    target = result.target
    assert target.label == "cup"
    assert box_iou(np.array([target.bbox]), np.array([COFFEE_CUP]))[0, 0] >= 0.5
    # WordNet: "coffee cup" is the same object as the detector's "cup" (an answer, not weak)
    assert (result.label_matches[0].label, result.label_matches[0].method) == ("cup", "synonym")
    # the learned mask covers the cup but not the whole box (the box holds saucer and table)
    x1, y1, x2, y2 = target.bbox
    box_area = (x2 - x1) * (y2 - y1)
    assert target.mask_source == "u2netp"
    assert 0.25 * box_area < target.mask_area < 0.95 * box_area
    u, v = target.mask_centroid
    assert COFFEE_CUP[0] < u < COFFEE_CUP[2] and COFFEE_CUP[1] < v < COFFEE_CUP[3]
    assert target.pose is None and result.pose_failure is None  # no depth given
    assert {"preprocess", "model", "decode", "segment"} <= set(timings.timings.ms)


def test_the_result_names_the_frame_it_came_from(perception, coffee):
    stamp_ns = 1_734_000_000_123_456_789  # more digits than a float second keeps
    frame = Frame(coffee.rgb, stamp_ns=stamp_ns, source="camera:head#7")
    result = _found(find_object(perception, frame, "cup"))
    assert (result.frame_id, result.stamp_ns, result.source) == (
        frame.frame_id,
        stamp_ns,
        "camera:head#7",
    )
    from vlaskills.jsonio import outcome_to_json

    shown = outcome_to_json(result)["frame"]
    assert shown["stamp_ns"] == stamp_ns and shown["source"] == "camera:head#7"


def test_mug_finds_the_cup_through_the_text_matcher(perception, coffee):
    result = _found(find_object(perception, coffee, "mug"))
    # the harmonised vocabulary has one "cup" (Open Images Mug and Coffee cup map to it)
    assert [(m.label, m.method) for m in result.label_matches] == [("cup", "synonym")]
    assert result.target.label == "cup"
    assert box_iou(np.array([result.target.bbox]), np.array([COFFEE_CUP]))[0, 0] >= 0.5


def test_person_is_found_and_laptop_is_not_found_with_evidence(perception, astronaut):
    assert _found(find_object(perception, astronaut, "person")).target.label == "person"
    failure = find_object(perception, astronaut, "laptop")
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.NOT_FOUND
    seen = [c["label"] for c in failure.evidence["candidates"]]
    assert seen[0] == "person" and "laptop" not in seen
    assert failure.message.startswith("no laptop in view; saw: person")
    queries = [h.args["query"] for h in failure.hints if h.action is HintAction.CHANGE_QUERY]
    assert "person" in queries
    # a hint names only labels in view, and another object is a marked substitute
    assert set(queries) <= set(seen)
    assert all(h.kind is HintKind.SUBSTITUTE for h in failure.hints if h.args.get("query"))


def test_unknown_word_is_not_found_with_the_vocabulary_as_hint(perception, coffee):
    # "giraffe" is a COCO label of the fused detector now; a xylophone is in neither set
    failure = find_object(perception, coffee, "xylophone")
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.NOT_FOUND
    assert "no label for 'xylophone'" in failure.message
    vocabulary = failure.evidence["vocabulary"]
    assert "cup" in vocabulary and "giraffe" in vocabulary and "xylophone" not in vocabulary
    seen = {c["label"] for c in failure.evidence["candidates"]}
    queries = [h.args["query"] for h in failure.hints if h.action is HintAction.CHANGE_QUERY]
    assert "cup" in queries
    assert set(queries) <= seen  # substitutes are only what is in view
    assert any(h.action is HintAction.ENABLE_BACKEND for h in failure.hints)


def test_weak_detection_is_low_confidence_not_absent(model_store, coffee):
    strict = Perception(
        load_config(overrides=["detection.score_threshold=0.9"]), models=model_store
    )
    failure = find_object(strict, coffee, "coffee cup")
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.LOW_CONFIDENCE
    candidate = failure.evidence["candidates"][0]
    assert candidate["label"] == "cup" and candidate["score"] < 0.9
    assert box_iou(np.array([candidate["bbox"]]), np.array([COFFEE_CUP]))[0, 0] >= 0.5
    # the fused members both see the cup: relaxing toward it is a recovery
    (relax,) = [h for h in failure.hints if h.action is HintAction.RETRY_WITH]
    assert relax.kind is HintKind.RECOVERY
    assert relax.args["set"]["detection.score_threshold"] < candidate["score"]


@pytest.mark.parametrize("query", ["", "   ", "x" * 301])
def test_bad_queries_are_invalid_input(perception, coffee, query):
    failure = find_object(perception, coffee, query)
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.INVALID_INPUT


def test_pose_on_the_real_rgbd_frame_matches_an_independent_lift(model_store, motorcycle):
    relaxed = Perception(
        load_config(overrides=["detection.score_threshold=0.15", "segmenter.backend=depth"]),
        models=model_store,
    )
    result = _found(find_object(relaxed, motorcycle, "motorcycle"))
    assert result.target.label == "motorcycle"
    pose = result.target.pose
    assert pose is not None and pose.frame_id == motorcycle.frame_id
    # lift the same mask independently: plain pinhole maths on the valid depths
    k, depth = motorcycle.intrinsics, motorcycle.depth
    v, u = np.nonzero(result.target.mask & (depth > 0))
    z = depth[v, u]
    keep = np.abs(z - np.median(z)) < 3 * 1.4826 * np.median(np.abs(z - np.median(z))) + 0.05
    xyz = np.stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z], 1)[keep].mean(0)
    np.testing.assert_allclose(pose.position, xyz, atol=0.03)
    assert 1.0 < pose.position[2] < 5.0  # a garage: metres, not millimetres


def test_depth_without_valid_readings_reports_why_there_is_no_pose(perception, coffee):
    frame = Frame(
        rgb=coffee.rgb,
        depth=np.zeros(coffee.rgb.shape[:2], np.float32),
        intrinsics=_intrinsics(coffee),
    )
    result = _found(find_object(perception, frame, "coffee cup"))
    assert result.target.pose is None
    assert result.pose_failure is not None and result.pose_failure.code is FailureCode.DEPTH_INVALID


def test_empty_mask_falls_back_to_the_box(model_store, coffee):
    # the depth segmenter has no depth here, so every mask is empty
    perception = Perception(load_config(overrides=["segmenter.backend=depth"]), models=model_store)
    target = _found(find_object(perception, coffee, "coffee cup")).target
    x1, y1, x2, y2 = target.bbox
    assert target.mask_source == "box"
    assert target.mask_area == pytest.approx((x2 - x1) * (y2 - y1), rel=0.02)


def _intrinsics(frame):
    from vlaskills.types import CameraIntrinsics

    h, w = frame.rgb.shape[:2]
    return CameraIntrinsics(500.0, 500.0, w / 2, h / 2, w, h)
