"""GroundQuery and VerifyObject on real images."""

import json

import numpy as np
import pytest
from skimage import data

from vlaskills.config import load_config
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.hints import HintAction, HintKind
from vlaskills.runtime import Perception
from vlaskills.skills.find_object import find_object
from vlaskills.skills.ground_query import ground_query
from vlaskills.skills.results import FindResult
from vlaskills.skills.verify_object import Verification, verify_object
from vlaskills.types import CameraIntrinsics, Frame

pytestmark = pytest.mark.model

# Hand-labelled cardboard boxes in the Middlebury 2014 motorcycle frame (741x500, xyxy).
# The default SSD does not detect these boxes at all (no "Box" above 0.05, even in tiles),
# so these tests feed labelled boxes through the `annotations` detector and exercise the
# grounding, segmentation and pose stages on the real image and ground-truth depth.
MIDDLEBURY_BOXES = {
    "top_shelf_large": (528, 30, 590, 98),
    "top_shelf_small": (588, 65, 636, 100),
    "top_shelf_flat": (635, 77, 680, 102),
    "bottom_shelf": (614, 184, 684, 272),
}


@pytest.fixture(scope="module")
def middlebury():
    left, _, disparity = data.stereo_motorcycle()
    f, cx, cy, doffs, baseline = 994.978, 311.193, 254.877, 31.086, 193.001
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = np.where(np.isfinite(disparity), f * baseline / (disparity + doffs) / 1000, 0)
    k = CameraIntrinsics(f, f, cx, cy, left.shape[1], left.shape[0])
    return Frame(rgb=left, depth=depth.astype(np.float32), intrinsics=k)


@pytest.fixture(scope="module")
def boxes_perception(tmp_path_factory, model_store):
    path = tmp_path_factory.mktemp("labels") / "boxes.json"
    rows = [{"label": "Box", "bbox": list(b)} for b in MIDDLEBURY_BOXES.values()]
    path.write_text(json.dumps({"boxes": rows}))
    config = load_config(
        overrides=[
            "detector.backend=annotations",
            f"detector.annotations.path={path}",
            "segmenter.backend=depth",
        ]
    )
    return Perception(config, models=model_store)


def _distance(frame, box):
    """Camera-to-object distance: the norm of the box's mean back-projected point."""
    x1, y1, x2, y2 = box
    k = frame.intrinsics
    v, u = np.nonzero(frame.depth[y1:y2, x1:x2] > 0)
    z = frame.depth[y1:y2, x1:x2][v, u]
    points = np.stack([(u + x1 - k.cx) * z / k.fx, (v + y1 - k.cy) * z / k.fy, z], axis=1)
    return float(np.linalg.norm(points.mean(axis=0)))


def _which(result: FindResult) -> str:
    box = tuple(int(v) for v in result.target.bbox)
    return next(name for name, b in MIDDLEBURY_BOXES.items() if b == box)


def test_box_on_the_right_and_nearest_box_differ_as_the_depth_says(boxes_perception, middlebury):
    right = ground_query(boxes_perception, middlebury, "the box on the right")
    nearest = ground_query(boxes_perception, middlebury, "the nearest box")
    assert isinstance(right, FindResult) and isinstance(nearest, FindResult)
    expected_right = max(MIDDLEBURY_BOXES, key=lambda n: sum(MIDDLEBURY_BOXES[n][::2]))
    distances = {n: _distance(middlebury, b) for n, b in MIDDLEBURY_BOXES.items()}
    expected_near = min(distances, key=distances.get)
    assert _which(right) == expected_right == "top_shelf_flat"
    # the top-shelf boxes lie within 1 cm of each other in distance: "nearest" must pick
    # one at the minimum up to that; the farthest is clearly (5 cm) the bottom-shelf box
    assert distances[_which(nearest)] <= distances[expected_near] + 0.01, distances
    assert _which(right) != _which(nearest)
    farthest = ground_query(boxes_perception, middlebury, "the farthest box")
    assert _which(farthest) == max(distances, key=distances.get) == "bottom_shelf"
    assert nearest.grounding.steps[-1].endswith("(3D)")
    assert nearest.target.pose is not None


def test_plain_the_box_with_four_equal_boxes_is_ambiguous(boxes_perception, middlebury):
    failure = ground_query(boxes_perception, middlebury, "the box")
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.AMBIGUOUS
    assert len(failure.evidence["candidates"]) == 4
    assert all("position" in c for c in failure.evidence["candidates"])
    assert isinstance(ground_query(boxes_perception, middlebury, "any box"), FindResult)


def test_ordinal_from_the_right(boxes_perception, middlebury):
    second = ground_query(boxes_perception, middlebury, "the second box from the right")
    assert _which(second) == "bottom_shelf"
    too_far = ground_query(boxes_perception, middlebury, "the fifth box from the left")
    assert isinstance(too_far, SkillFailure) and too_far.code is FailureCode.NOT_FOUND


def test_red_cup_grounds_and_verifies_blue_cup_does_not(perception, coffee):
    found = find_object(perception, coffee, "the red cup")
    assert isinstance(found, FindResult) and found.target.label == "cup"
    x1, y1, x2, y2 = found.target.bbox  # on the hand-labelled cup (174, 19, 408, 306)
    assert x1 < 291 < x2 and y1 < 162 < y2 and x2 - x1 < 300
    assert found.grounding is not None and found.grounding.steps == ("colour red: kept 1 of 1",)
    verdict = verify_object(perception, coffee, found.target, "red cup")
    assert isinstance(verdict, Verification) and verdict.passed and verdict.margin > 0.1
    failed = verify_object(perception, coffee, found.target, "blue cup")
    assert isinstance(failed, SkillFailure) and failed.code is FailureCode.VERIFICATION_FAILED
    scores = failed.evidence["scores"]
    assert scores["red cup"] > scores["blue cup"]
    (red,) = [h for h in failed.hints if h.action is HintAction.CHANGE_QUERY]
    assert red.kind is HintKind.SUBSTITUTE and red.args == {"query": "red cup"}
    blue = find_object(perception, coffee, "the blue cup")
    assert isinstance(blue, SkillFailure) and blue.code is FailureCode.NOT_FOUND
    assert blue.evidence["candidates"][0]["colour"] == "red"


def test_non_colour_attribute_needs_another_verifier(perception, coffee):
    target = find_object(perception, coffee, "coffee cup").target
    failure = verify_object(perception, coffee, target, "ceramic cup")
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.BACKEND_UNAVAILABLE
    assert any(
        h.action is HintAction.ENABLE_BACKEND and h.args["backend"] == "clip_onnx"
        for h in failure.hints
    )


def test_unknown_reference_and_unparsed_words_are_reported(perception, coffee):
    result = find_object(perception, coffee, "the cup on the counter")
    assert isinstance(result, FindResult)
    assert any("counter" in note for note in result.grounding.unevaluated)
    between = find_object(perception, coffee, "the cup between the spoon and the saucer")
    assert isinstance(between, FindResult)
    assert any("between" in note for note in between.grounding.unevaluated)


def test_relation_with_a_missing_reference_is_not_found(perception, astronaut):
    failure = find_object(perception, astronaut, "the person next to the laptop")
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.NOT_FOUND
    assert "laptop" in failure.message


def test_a_missing_reference_names_what_is_in_view_with_its_article(perception, middlebury):
    # "the object on the bench": no bench seen; the substitute drops the relation
    failure = find_object(perception, middlebury, "the object on the bench")
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.NOT_FOUND
    assert "an object is in view but no bench" in failure.hints[0].text
