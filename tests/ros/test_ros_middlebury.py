"""FindObject across processes on the real Middlebury 2014 frame at its native 741x500.

A camera process publishes the left view with its ground-truth depth (32FC1 metres)
and CameraInfo (f = 994.978 px, cx = 311.193, cy = 254.877) on /native/...; a skill
server with the default config (the fused detector) listens there; this process
asks for "motorcycle". The answer is checked against the hand label
(eval/real/middlebury/annotations.json, annotation 6) and the ground-truth depth,
and against the same skill run offline on the same frame.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from tests.ros.rosutil import ROOT, Proc, start_node, wait_until
from vlaskills.jsonio import envelope
from vlaskills.samples import middlebury_frame
from vlaskills.skills.registry import run_skill

SUCCEEDED = 4  # action_msgs/GoalStatus
NODE = "vlaskills_native"
PREFIX = "/native"
NAMESPACE = "/native_skills"
MOTORCYCLE_ANNOTATION = 6
YELLOW_BOTTLE_ANNOTATION = 5

# the native frame as a camera driver would send it, twice a second (SIGINT stops it)
CAMERA = """
import time
import rclpy
from rclpy.executors import ExternalShutdownException
from vlaskills.samples import middlebury_frame
from vlaskills.ros.sample_camera import SampleCamera

rclpy.init()
node = rclpy.create_node("vlaskills_native_camera")
camera = SampleCamera(node, middlebury_frame(), "{prefix}")
try:
    while rclpy.ok():
        camera.publish()
        time.sleep(0.5)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


def hand_label(annotation_id: int) -> tuple[str, np.ndarray]:
    """(category name, box xyxy) of one annotation; the file holds xywh."""
    data = json.loads((ROOT / "eval/real/middlebury/annotations.json").read_text())
    (ann,) = [a for a in data["annotations"] if a["id"] == annotation_id]
    (cat,) = [c for c in data["categories"] if c["id"] == ann["category_id"]]
    x, y, w, h = ann["bbox"]
    return str(cat["name"]), np.array([x, y, x + w, y + h], dtype=np.float64)


def hand_box_at(annotation_id: int, width: int, height: int) -> np.ndarray:
    """The hand label's box xyxy scaled from the native 741x500 to ``width`` x ``height``."""
    _, box = hand_label(annotation_id)
    return box * np.array([width / 741, height / 500, width / 741, height / 500])


def iou(a: np.ndarray, b: np.ndarray) -> float:
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return float(inter / union)


def _posed(client: Any) -> bool:
    goal = client.goal("find_object", query="motorcycle", fresh_frame=True, timeout=10.0)
    _, result, _ = client.run_goal("find_object", goal, 90, namespace=NAMESPACE)
    return bool(result.success and result.target.has_pose)


@pytest.fixture(scope="module")
def native_node(rclpy_ready: None, ros_client: Any) -> Iterator[Proc]:
    """A camera on the native frame and a skill server (default config) reading it."""
    camera = Proc([sys.executable, "-c", CAMERA.format(prefix=PREFIX)], "native_camera")
    node = start_node(
        NODE,
        f"color_topic:={PREFIX}/color/image_raw",
        f"depth_topic:={PREFIX}/aligned_depth_to_color/image_raw",
        f"camera_info_topic:={PREFIX}/color/camera_info",
        f"action_namespace:={NAMESPACE.strip('/')}",
        f"detections_topic:={PREFIX}/detections",
        f"object_pose_topic:={PREFIX}/object_pose",
        f"debug_image_topic:={PREFIX}/debug_image",
        f"markers_topic:={PREFIX}/markers",
        "continuous.enabled:=false",  # goals only: the 2-core machine has other tests
        "publish_debug_image:=false",
    )
    try:
        ros_client.wait_for_node_ready(NODE)
        # until the node has paired a frame with its CameraInfo (a frame that arrived
        # before the first CameraInfo has no intrinsics, so no pose)
        wait_until(lambda: _posed(ros_client), 60, "a native frame with CameraInfo at the node")
    except AssertionError as exc:
        raise AssertionError(
            f"{exc}; the node's log:\n{node.log()[-3000:]}\ncamera's:\n{camera.log()[-2000:]}"
        ) from None
    yield node
    assert camera.alive(), f"the camera died:\n{camera.log()[-3000:]}"
    assert node.alive(), f"the node died:\n{node.log()[-3000:]}"
    camera.stop()
    status = node.stop()
    assert status == 0, f"exit status {status}:\n{node.log()[-3000:]}"


def test_find_motorcycle_on_the_native_frame(ros_client, native_node, model_store):
    goal = ros_client.goal("find_object", query="motorcycle", fresh_frame=True, timeout=10.0)
    status, result, _ = ros_client.run_goal("find_object", goal, 90, namespace=NAMESPACE)
    payload = json.loads(result.result_json)
    assert status == SUCCEEDED and result.success, (payload, native_node.log()[-2000:])

    # the label and the box of the hand label
    name, label_box = hand_label(MOTORCYCLE_ANNOTATION)
    assert name == "motorcycle"
    assert result.target.label == "motorcycle"
    box = np.asarray(result.target.bbox, dtype=np.float64)
    assert iou(box, label_box) >= 0.7, (box.tolist(), label_box.tolist(), iou(box, label_box))

    # the pose: in the camera frame, z inside the ground-truth depth of the labelled box
    frame = middlebury_frame()
    assert (result.header.frame_id, frame.width, frame.height) == (
        "camera_color_optical_frame",
        741,
        500,
    )
    assert result.target.has_pose, result.pose_failure.message
    pose = result.target.pose.pose
    assert pose.header.frame_id == "camera_color_optical_frame"
    x1, y1, x2, y2 = label_box.astype(int)
    truth = frame.depth[y1:y2, x1:x2]
    truth = truth[truth > 0]  # 0: unknown disparity
    z = pose.pose.position.z
    assert truth.min() <= z <= truth.max(), (z, float(truth.min()), float(truth.max()))
    # the motorcycle is the near part of that box (the far wall is at 4-5 m)
    assert np.percentile(truth, 5) <= z <= np.median(truth), (z, np.percentile(truth, [5, 50]))

    # the same skill offline on the same pixels, depth and intrinsics: the same answer
    from vlaskills.runtime import Perception

    stamp_ns = result.header.stamp.sec * 10**9 + result.header.stamp.nanosec
    offline = envelope(
        "find_object",
        run_skill(
            "find_object",
            Perception(models=model_store),
            dataclasses.replace(frame, stamp_ns=stamp_ns),
            {"query": "motorcycle"},
        ),
    )
    target = offline["result"]["target"]
    assert payload["result"]["target"]["label"] == target["label"] == "motorcycle"
    assert np.allclose(box, target["bbox"], atol=0.06)
    position = [pose.pose.position.x, pose.pose.position.y, z]
    assert np.allclose(position, target["pose"]["position"], atol=1e-4)


def test_the_camera_info_is_the_native_calibration(ros_client, native_node):
    from sensor_msgs.msg import CameraInfo

    infos = ros_client.subscribe(CameraInfo, f"{PREFIX}/color/camera_info")
    info = wait_until(lambda: infos.snapshot(), 10, "native CameraInfo")[-1]
    assert (info.width, info.height) == (741, 500)
    assert list(info.k) == pytest.approx(
        [994.978, 0.0, 311.193, 0.0, 994.978, 254.877, 0.0, 0.0, 1.0]
    )


def test_grasp_the_yellow_bottle_on_the_shelf(ros_client, native_node):
    """A small object: the full frame misses it (NanoDet ~0.09), the zoom pass finds it.

    Its score depends on how many zoom crops fit the time budget, so the check is against
    the hand label and the ground truth, not an exact offline replay.
    """
    goal = ros_client.goal(
        "propose_grasp", query="the yellow bottle", fresh_frame=True, timeout=10.0
    )
    status, result, _ = ros_client.run_goal("propose_grasp", goal, 120, namespace=NAMESPACE)
    payload = json.loads(result.result_json)
    assert status == SUCCEEDED and result.success, (payload, native_node.log()[-2000:])
    name, label_box = hand_label(YELLOW_BOTTLE_ANNOTATION)
    assert name == "bottle" and result.target.label == "bottle"
    box = np.asarray(result.target.bbox, dtype=np.float64)
    assert iou(box, label_box) >= 0.6, (box.tolist(), label_box.tolist(), iou(box, label_box))
    assert "zoom" in payload["timing_ms"]  # found by the second look
    frame = middlebury_frame()
    x1, y1, x2, y2 = label_box.astype(int)
    truth = frame.depth[y1:y2, x1:x2]
    truth = truth[truth > 0]
    z = result.pose.pose.pose.position.z
    assert truth.min() <= z <= truth.max(), (z, float(truth.min()), float(truth.max()))
    grasp = result.grasp
    assert grasp.pose.header.frame_id == "camera_color_optical_frame"
    assert 0 < grasp.object_width <= grasp.width <= 0.085  # fits the default gripper
