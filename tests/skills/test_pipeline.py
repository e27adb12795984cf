"""The skills' shared pipeline: a query read once, objects placed once, a given object."""

import dataclasses

import numpy as np
import pytest

from vlaskills.config import load_config
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.runtime import Perception
from vlaskills.skills._pipeline import Query, read_query
from vlaskills.skills.find_object import find_object
from vlaskills.skills.ground_query import ground_query
from vlaskills.skills.localize_pose import Localization
from vlaskills.skills.registry import GraspPlan, ObjectContext, run_skill
from vlaskills.types import CameraIntrinsics, Frame


@pytest.mark.parametrize(
    ("query", "text", "noun", "plain"),
    [
        ("  mug ", "mug", "mug", True),
        ("the red cup on the left", "the red cup on the left", "cup", False),
        ("any object", "any object", "object", True),
    ],
)
def test_a_query_is_read_once_into_its_text_and_parse(query, text, noun, plain):
    read = read_query(query)
    assert isinstance(read, Query)
    assert (read.text, read.noun, read.is_plain) == (text, noun, plain)


@pytest.mark.parametrize("query", ["", "the", "cup\0", "x" * 301, None])
def test_a_query_no_skill_can_act_on_is_invalid_input(query):
    read = read_query(query)
    assert isinstance(read, SkillFailure) and read.code is FailureCode.INVALID_INPUT


@pytest.mark.model
def test_every_grounded_candidate_carries_its_pose_failure(perception, coffee):
    """Depth with no valid reading: each candidate says why it has no pose, and the
    result's pose_failure is the target's own (no second estimate)."""
    h, w = coffee.rgb.shape[:2]
    frame = Frame(
        rgb=coffee.rgb,
        depth=np.zeros((h, w), np.float32),
        intrinsics=CameraIntrinsics(600.0, 600.0, w / 2, h / 2, w, h),
    )
    result = ground_query(perception, frame, "the red cup")
    assert not isinstance(result, SkillFailure), result
    assert all(c.pose is None for c in result.candidates)
    assert all(c.pose_failure.code is FailureCode.DEPTH_INVALID for c in result.candidates)
    assert result.pose_failure is result.target.pose_failure


@pytest.mark.model
def test_a_given_object_is_localized_and_grasped_without_finding_it_again(
    perception, model_store, motorcycle
):
    """The Middlebury motorcycle (0.75) is not found at a 0.9 threshold; handed over in an
    ObjectContext, that strict runtime localizes and grasps the object the default found."""
    found = find_object(perception, motorcycle, "motorcycle")
    assert not isinstance(found, SkillFailure), found
    strict = Perception(
        load_config(overrides=["detection.score_threshold=0.9", "grasp.max_opening=1.0"]),
        models=model_store,
    )
    args = {"query": "motorcycle"}
    alone = run_skill("localize_pose", strict, motorcycle, args)
    assert isinstance(alone, SkillFailure) and alone.code is FailureCode.LOW_CONFIDENCE
    located = run_skill("localize_pose", strict, motorcycle, args, ObjectContext(found.target))
    assert isinstance(located, Localization) and located.target is found.target
    # placed by the find, not estimated again; localize says which centre it is (a motorcycle
    # names no solid: the visible-surface centroid)
    assert dataclasses.replace(located.pose, centre=None) == found.target.pose
    assert located.pose.centre is not None and located.pose.centre.method == "surface_centroid"
    plan = run_skill("propose_grasp", strict, motorcycle, args, ObjectContext(found.target))
    assert isinstance(plan, GraspPlan) and plan.localization.target is found.target


def test_many_other_objects_never_push_the_queried_label_out():
    from vlaskills.config import DetectionConfig
    from vlaskills.skills._pipeline import _select_wanted
    from vlaskills.types import Detections

    config = DetectionConfig(max_detections=5)
    # 30 confident solids side by side, and one bottle scoring below all of them
    boxes = [[40.0 * i, 0.0, 40.0 * i + 30, 30.0] for i in range(30)] + [[0.0, 100, 20, 160]]
    scores = [0.9] * 30 + [0.4]
    raw = Detections(
        np.array(boxes, dtype=np.float32),
        np.array(scores, dtype=np.float32),
        tuple(["box"] * 30 + ["bottle"]),
    )
    seen, relevant, strong = _select_wanted(raw, {"bottle"}, config)
    assert len(seen) == 5 and "bottle" not in seen.labels  # evidence: the best five
    assert relevant.labels == ("bottle",) and strong.labels == ("bottle",)
