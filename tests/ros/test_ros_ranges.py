"""The running node enforces the config's declared ranges and the per-call override list
(issue 11, items 9 and 10): a SetParameters of detection.score_threshold 2.0 used to answer
successful, and a goal's overrides accepted a model path."""

from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.usefixtures("skill_node")

NODE = "vlaskills_node"
ABORTED = 6  # action_msgs/GoalStatus


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("detection.score_threshold", 2.0),
        ("detection.score_threshold", math.nan),
        ("detection.nms_iou", -1.0),
        ("detection.max_detections", 0),
        ("pose.min_points", -1),
        ("grasp.max_opening", -1.0),
        ("frames.camera_rotation", [0.0, 0.0, 0.0, 0.0]),
    ],
)
def test_set_parameters_out_of_range_is_refused(ros_client, name, value):
    results = ros_client.set_parameters(NODE, **{name: value})
    assert not results[0].successful and name in results[0].reason, results[0].reason
    assert "expected" in results[0].reason


def test_set_parameters_in_range_still_succeeds(ros_client):
    try:
        results = ros_client.set_parameters(NODE, **{"detection.score_threshold": 0.2})
        assert results[0].successful, results[0].reason
    finally:
        ros_client.set_parameters(NODE, **{"detection.score_threshold": 0.15})


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("detector.mobilenet_ssd.model=/etc/passwd", "cannot be changed per call"),
        ("frames.base_frame=world", "cannot be changed per call"),
        ("detection.score_threshold=2.0", "expected a number in [0, 1]"),
    ],
)
def test_goal_overrides_use_the_per_call_list_and_the_ranges(ros_client, override, message):
    goal = ros_client.goal("find_object", query="motorcycle", overrides=[override])
    status, result, _ = ros_client.run_goal("find_object", goal)
    assert status == ABORTED and result.failure.code == "INVALID_INPUT"
    assert message in result.failure.message
