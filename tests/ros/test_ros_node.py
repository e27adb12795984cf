"""The skill server across processes: a camera replaying the Middlebury RGB-D frame, the node,
and this process as the client. Each action's result equals the offline result on the same
frame under the same config (the base transform comes from /tf_static in the node and from
the config offline)."""

from __future__ import annotations

import dataclasses
import json
import math
import time

import numpy as np
import pytest

from tests.ros.rosutil import BASE_FRAME, wait_until
from tests.ros.test_ros_middlebury import MOTORCYCLE_ANNOTATION, hand_box_at, iou
from vlaskills.jsonio import envelope
from vlaskills.samples import sample_frame
from vlaskills.serving import CONTRACT_VERSION
from vlaskills.skills.registry import run_skill

pytestmark = pytest.mark.usefixtures("skill_node")

SUCCEEDED, CANCELED, ABORTED = 4, 5, 6  # action_msgs/GoalStatus


def close(a, b, tol=1e-3, path="") -> None:
    """Equal JSON, numbers within ``tol`` (the base transform travels as float64 messages)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{path}: keys {set(a) ^ set(b)}"
        for key in a:
            close(a[key], b[key], tol, f"{path}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: {a} != {b}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            close(x, y, tol, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert math.isclose(a, b, abs_tol=tol), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def offline_envelope(offline, skill: str, args: dict, result) -> dict:
    """The offline result on the frame the node used (same pixels, depth, intrinsics, stamp)."""
    stamp_ns = result.header.stamp.sec * 10**9 + result.header.stamp.nanosec
    # the node names the image it used ("ros:<n> (<topic>)"); the offline run uses its name
    shown = json.loads(result.result_json).get("result", {}).get("frame", {})
    source = shown.get("source", "")
    assert not shown or (source.startswith("ros:") and "/camera/color/image_raw" in source)
    frame = dataclasses.replace(sample_frame()[0], stamp_ns=stamp_ns, source=source)
    payload = envelope(skill, run_skill(skill, offline, frame, args))
    payload.pop("timing_ms", None)
    return payload


# What the default (fused NanoDet + SSD) detector answers on the 640x480 Middlebury frame
# at the node's threshold 0.15: the motorcycle (0.83, IoU ~0.8 with the hand label).
# Every case of the offline comparison answers from that full-frame pass: a miss starts
# the zoom pass, whose crops depend on its time budget, so its evidence is not
# reproducible between two processes.
MOTORCYCLE_BOX = hand_box_at(MOTORCYCLE_ANNOTATION, 640, 480)  # the hand label, 640x480
CASES = [
    ("find_object", {"query": "motorcycle"}, True),
    ("localize_pose", {"query": "motorcycle"}, True),
    ("ground_query", {"query": "the largest object"}, True),
    ("verify_object", {"description": "motorcycle"}, True),  # re-detected on the crop
    # the hand label says red, but the colour verifier reads the box (garage floor and
    # wall around the bike) as gray 0.41 against red 0.16: an honest VERIFICATION_FAILED
    ("verify_object", {"description": "red motorcycle"}, False),
    # the box holds a motorcycle: re-detecting 'table' on the crop fails (0.00 vs 0.83)
    ("verify_object", {"description": "red table", "box": MOTORCYCLE_BOX.tolist()}, False),
    ("propose_grasp", {"query": "motorcycle", "max_opening": 1.0}, True),
    ("propose_grasp", {"query": "motorcycle"}, False),  # 86 cm across, the gripper opens 8.5
]
FAILURES = {
    ("verify_object", "red motorcycle"): "VERIFICATION_FAILED",
    ("verify_object", "red table"): "VERIFICATION_FAILED",
    ("propose_grasp", "motorcycle"): "GRASP_INFEASIBLE",
}


@pytest.mark.parametrize(("skill", "args", "ok"), CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES])
def test_action_equals_the_offline_result(ros_client, offline, skill, args, ok):
    status, result, stages = ros_client.run_goal(skill, ros_client.goal(skill, **args))
    payload = json.loads(result.result_json)
    assert payload.pop("timing_ms") and payload["contract_version"] == CONTRACT_VERSION
    close(payload, offline_envelope(offline, skill, args, result))
    assert result.success is ok and payload["ok"] is ok
    assert status == (SUCCEEDED if ok else ABORTED)
    # the skill's own stages stream back; rclpy drops feedback that arrives before the
    # client has processed the goal response, so the first stages may be missing
    assert set(stages) & {"decode", "select", "segment", "pose", "verify", "grasp"}, stages
    assert result.header.frame_id == "camera_color_optical_frame"
    if not ok:
        what = args.get("description") or args.get("query")
        assert result.failure.code == payload["failure"]["code"] == FAILURES[(skill, what)]
        assert result.failure.hints
        return
    assert result.failure.code == ""
    target = payload["result"]["target"]
    assert result.target.label == target["label"]
    assert np.allclose(result.target.bbox, target["bbox"], atol=0.06)
    if skill in ("localize_pose", "propose_grasp"):
        pose = result.pose.pose
        assert pose.header.frame_id == "camera_color_optical_frame"
        position = [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z]
        assert np.allclose(position, payload["result"]["pose"]["position"], atol=1e-4)
    if skill == "localize_pose":  # the camera → base transform came from /tf_static
        assert result.has_pose_in_base
        assert result.pose_in_base.pose.header.frame_id == BASE_FRAME
        in_base = payload["result"]["pose_in_base"]["position"]
        p = result.pose_in_base.pose.pose.position
        assert np.allclose([p.x, p.y, p.z], in_base, atol=1e-4)
    if skill == "propose_grasp":
        assert result.grasp.strategy == payload["result"]["grasp"]["strategy"]
        assert result.has_grasp_in_base
    assert result.target.label == "motorcycle"
    assert iou(np.asarray(result.target.bbox), MOTORCYCLE_BOX) >= 0.7
    if skill == "verify_object":
        v = result.verification
        assert v.passed and v.description == "motorcycle" and v.verifier == "fusion re-detection"
        assert v.prompts[0] == "motorcycle (re-detected)" and v.scores[0] >= 0.5


def test_not_found_comes_with_evidence(ros_client):
    status, result, _ = ros_client.run_goal(
        "find_object", ros_client.goal("find_object", query="laptop")
    )
    assert status == ABORTED and not result.success
    failure = result.failure
    assert failure.code == "NOT_FOUND" and "laptop" in failure.message
    labels = {c.label for c in failure.candidates}
    assert "motorcycle" in labels and "laptop" not in labels
    assert all(c.bbox[2] > c.bbox[0] and 0 < c.score <= 1 for c in failure.candidates)
    # Failure.msg keeps the sentences; result_json carries the hints as data
    hints = json.loads(result.result_json)["failure"]["hints"]
    assert list(failure.hints) == [h["text"] for h in hints]
    substitutes = [h for h in hints if h["kind"] == "substitute"]
    assert substitutes and substitutes[0]["action"] == "change_query"
    assert {h["args"]["query"] for h in substitutes} <= {c.label for c in failure.candidates}
    evidence = json.loads(failure.evidence_json)
    assert [c["label"] for c in evidence["candidates"]] == [c.label for c in failure.candidates]


def test_per_goal_overrides_and_bad_arguments(ros_client):
    # the motorcycle scores 0.83: below a per-goal threshold of 0.9
    goal = ros_client.goal(
        "find_object", query="motorcycle", overrides=["detection.score_threshold=0.9"]
    )
    status, result, _ = ros_client.run_goal("find_object", goal)
    assert status == ABORTED and result.failure.code == "LOW_CONFIDENCE"
    assert "motorcycle" in result.failure.message and "0.90" in result.failure.message
    goal = ros_client.goal("find_object", query="motorcycle", overrides=["detection.no_such_key=1"])
    status, result, _ = ros_client.run_goal("find_object", goal)
    assert result.failure.code == "INVALID_INPUT" and "no_such_key" in result.failure.message
    goal = ros_client.goal("verify_object", description="red table", box=[5.0, 5.0, 1.0, 1.0])
    status, result, _ = ros_client.run_goal("verify_object", goal)
    assert result.failure.code == "INVALID_INPUT" and "box" in result.failure.message


def test_cancel_stops_the_skill_at_the_next_stage(ros_client):
    # "the largest object": every candidate is segmented (a long stage), then posed
    goal = ros_client.goal("ground_query", query="the largest object")
    start = time.monotonic()
    status, result, stages = ros_client.run_goal("ground_query", goal, cancel_on_stage="segment")
    assert status == CANCELED, (status, stages, result.failure.message)
    assert result.failure.code == "CANCELLED" and not result.success
    assert stages[-1] == "segment"  # nothing ran after the stage the cancel arrived in
    assert json.loads(result.result_json)["failure"]["code"] == "CANCELLED"
    assert time.monotonic() - start < 30


def test_fresh_frame_waits_for_a_newer_frame(ros_client):
    goal = ros_client.goal("find_object", query="motorcycle", fresh_frame=True, timeout=5.0)
    sent = time.time()
    status, result, _ = ros_client.run_goal("find_object", goal)
    assert status == SUCCEEDED  # ("waiting_for_frame" feedback may precede the goal response)
    stamp = result.header.stamp.sec + result.header.stamp.nanosec * 1e-9
    assert stamp >= sent - 0.05  # taken after the goal was sent (same clock)


def test_continuous_detections_and_a_live_target_query(ros_client):
    from geometry_msgs.msg import PoseStamped
    from vision_msgs.msg import Detection2DArray
    from visualization_msgs.msg import MarkerArray

    detections = ros_client.subscribe(Detection2DArray, "/vision/detections")
    poses = ros_client.subscribe(PoseStamped, "/vision/object_pose")
    markers = ros_client.subscribe(MarkerArray, "/vision/markers")
    wait_until(lambda: len(detections) >= 3, 10, "continuous detections")
    # no target query: everything above the threshold (0.15), the motorcycle among them
    latest = detections.snapshot()[-1].detections
    assert "motorcycle" in {d.results[0].hypothesis.class_id for d in latest}
    assert all(d.results[0].hypothesis.score >= 0.15 for d in latest)
    results = ros_client.set_parameters("vlaskills_node", target_query="motorcycle")
    assert all(r.successful for r in results)
    try:
        pose = wait_until(lambda: poses.snapshot(), 15, "the target's pose")[-1]
        assert pose.header.frame_id == "camera_color_optical_frame"
        assert 2.2 < pose.pose.position.z < 2.7  # ground truth: the bike at 2.2-2.6 m
        latest = wait_until(
            lambda: [
                m
                for m in detections.snapshot()
                if m.detections and m.detections[0].results[0].hypothesis.class_id == "motorcycle"
            ],
            10,
            "target detections",
        )[-1]
        assert latest.detections[0].results[0].pose.pose.position.z == pytest.approx(
            pose.pose.position.z, abs=0.05
        )
        boxes = wait_until(
            lambda: [m for m in markers.snapshot() if len(m.markers) >= 3], 10, "markers"
        )
        assert boxes[-1].markers[1].header.frame_id == "camera_color_optical_frame"
    finally:
        ros_client.set_parameters("vlaskills_node", target_query="")
    rejected = ros_client.set_parameters("vlaskills_node", **{"continuous.max_rate": -1.0})
    assert not rejected[0].successful and "max_rate" in rejected[0].reason
    rejected = ros_client.set_parameters("vlaskills_node", **{"detection.nms_iou": "high"})
    assert not rejected[0].successful


def test_debug_image_while_someone_watches(ros_client):
    from sensor_msgs.msg import Image

    from vlaskills.ros.inputs import sensor_qos

    images = ros_client.subscribe(Image, "/vision/debug_image", sensor_qos(2))
    image = wait_until(lambda: images.snapshot(), 10, "a debug image")[-1]
    assert (image.encoding, image.width, image.height) == ("rgb8", 640, 480)
    assert image.header.frame_id == "camera_color_optical_frame"


def test_the_bounded_rate_is_kept(ros_client):
    from vision_msgs.msg import Detection2DArray

    inbox = ros_client.subscribe(Detection2DArray, "/vision/detections")
    time.sleep(3.0)
    count = len(inbox)
    assert 5 <= count <= 5 * 3 + 2  # continuous.max_rate 5 Hz on a 10 Hz camera
