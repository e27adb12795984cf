"""Tracked detections across processes: ids, Detection3DArray and the instance-mask image.

This process publishes the crossing sequence (tests/perception/crossing.py: two
equal cylinders crossing on a table, the far one hidden for a dozen frames;
320x240 rgb8, exact 32FC1 depth, CameraInfo, one stamp per frame at 10 Hz) to a
real ``vlaskills_node`` running the ``depth_objects`` detector in continuous mode.
All 100 frames go through the node, one at a time (the next is sent once the
node has published the last one, so none is skipped). Which cup a detection is
comes from the renderer's owner image, read through the instance-mask pixels the
node published for that detection's id.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from tests.perception.crossing import (
    FAR,
    NEAR,
    RADIUS,
    CrossingFrame,
    camera_pose,
    crossing_frames,
    owner_of,
)
from tests.ros.rosutil import Proc, start_node, wait_until

NODE = "vlaskills_tracking"
BASE = "table"  # the node's base frame: 3D detections are given there
PREFIX = "/crossing"
FRAMES = 100
TRANSITION_ACTIVATE, TRANSITION_DEACTIVATE = 3, 4  # lifecycle_msgs/Transition


def stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


class CrossingCamera:
    """Publishers of the sequence's topics and subscriptions to the node's outputs."""

    def __init__(self, client: Any) -> None:
        from sensor_msgs.msg import CameraInfo, Image
        from vision_msgs.msg import Detection2DArray, Detection3DArray

        self.color = client.publisher(Image, f"{PREFIX}/color/image_raw")
        self.depth = client.publisher(Image, f"{PREFIX}/depth/image_raw")
        self.info = client.publisher(CameraInfo, f"{PREFIX}/color/camera_info")
        self.detections = client.subscribe(Detection2DArray, f"{PREFIX}/detections")
        self.detections_3d = client.subscribe(Detection3DArray, f"{PREFIX}/detections_3d")
        self.masks = client.subscribe(Image, f"{PREFIX}/instance_mask")

    def send(self, item: CrossingFrame, stamp: int) -> None:
        from vlaskills.ros.messages import header
        from vlaskills.ros.sample_camera import camera_info
        from vlaskills.sources.conversions import image_from_array

        head = header(stamp, item.frame.frame_id)
        self.info.publish(camera_info(item.frame, head))
        self.depth.publish(image_from_array(item.frame.depth, "32FC1", head))
        self.color.publish(image_from_array(item.frame.rgb, "rgb8", head))

    def outputs(self, stamp: int) -> tuple[Any, Any, Any] | None:
        """(Detection2DArray, Detection3DArray, mask Image) of ``stamp``, once all came."""
        found = []
        for inbox in (self.detections, self.detections_3d, self.masks):
            match = [m for m in inbox.snapshot() if stamp_ns(m.header) == stamp]
            if not match:
                return None
            found.append(match[-1])
        return found[0], found[1], found[2]

    def run(self, item: CrossingFrame, stamp: int, timeout: float = 20.0) -> tuple[Any, Any, Any]:
        self.send(item, stamp)
        return wait_until(lambda: self.outputs(stamp), timeout, f"the outputs of frame {stamp}")


def mask_array(msg: Any) -> np.ndarray:
    assert msg.encoding == "mono16" and msg.step == 2 * msg.width
    dtype = ">u2" if msg.is_bigendian else "<u2"
    return np.frombuffer(bytes(msg.data), dtype).reshape(msg.height, msg.width)


@pytest.fixture(scope="module")
def tracking_node(rclpy_ready: None, ros_client: Any) -> Iterator[Proc]:
    translation, rotation = camera_pose()
    node = start_node(
        NODE,
        f"color_topic:={PREFIX}/color/image_raw",
        f"depth_topic:={PREFIX}/depth/image_raw",
        f"camera_info_topic:={PREFIX}/color/camera_info",
        f"detections_topic:={PREFIX}/detections",
        f"detections_3d_topic:={PREFIX}/detections_3d",
        f"instance_mask_topic:={PREFIX}/instance_mask",
        f"object_pose_topic:={PREFIX}/object_pose",
        f"debug_image_topic:={PREFIX}/debug_image",
        f"markers_topic:={PREFIX}/markers",
        "action_namespace:=crossing_skills",
        "detector.backend:=depth_objects",
        "continuous.max_rate:=100.0",
        "publish_debug_image:=false",
        "max_frame_age:=30.0",
        f"frames.base_frame:={BASE}",
        f"frames.camera_translation:={list(translation)}",
        f"frames.camera_rotation:={list(rotation)}",
    )
    try:
        ros_client.wait_for_node_ready(NODE, 90)
    except AssertionError as exc:
        raise AssertionError(f"{exc}; the node's log:\n{node.log()[-3000:]}") from None
    yield node
    assert node.alive(), f"the node died:\n{node.log()[-3000:]}"
    status = node.stop()
    assert status == 0, f"exit status {status}:\n{node.log()[-3000:]}"


@pytest.fixture(scope="module")
def rendered() -> list[CrossingFrame]:
    return list(crossing_frames(FRAMES))


@pytest.fixture(scope="module")
def crossing(ros_client: Any, tracking_node: Proc, rendered: list[CrossingFrame]) -> dict[str, Any]:
    """The 100 frames through the node: per frame (truth, 2D, 3D, mask image)."""
    camera = CrossingCamera(ros_client)
    frames = rendered
    try:
        # until the node has the CameraInfo and sees the mask subscriber: frame 0, stamped
        # before the sequence (the tracker sees the cups standing still there)
        first_outputs(camera, frames[0], frames[0].frame.stamp_ns - 2_000_000_000)
        results = [(item, *camera.run(item, item.frame.stamp_ns)) for item in frames]
    except AssertionError as exc:
        raise AssertionError(f"{exc}; the node's log:\n{tracking_node.log()[-3000:]}") from None
    return {"camera": camera, "frames": frames, "results": results}


def first_outputs(camera: CrossingCamera, item: CrossingFrame, stamp: int) -> tuple[Any, ...]:
    """Send ``item`` at stamps from ``stamp`` on, 50 ms apart, until the node answers one
    (a frame that came before its CameraInfo has no intrinsics: no detection)."""
    for attempt in range(40):
        at = stamp + attempt * 50_000_000
        camera.send(item, at)
        try:
            return wait_until(lambda at=at: camera.outputs(at), 1.5, "")
        except AssertionError:
            continue
    raise AssertionError("no outputs from the node for 40 frames")


def test_track_ids_stay_with_each_cylinder_through_the_crossing(crossing):
    ids = defaultdict(list)  # cup → the ids of its "cylinder" detections, frame by frame
    unseen_far = 0
    for item, d2, _, image_msg in crossing["results"]:
        image = mask_array(image_msg)
        cups = set()
        for det in d2.detections:
            assert det.id.isdigit() and int(det.id) > 0, det.id
            cup = owner_of(item.owner, image == int(det.id))
            if det.results[0].hypothesis.class_id == "cylinder" and cup is not None:
                ids[cup].append(det.id)
                cups.add(cup)
        unseen_far += FAR not in cups
    near, far = set(ids[NEAR]), set(ids[FAR])
    print(f"through the node: near cup ids {near}, far cup ids {far}, far unseen {unseen_far}")
    assert len(ids[NEAR]) >= 95 and len(ids[FAR]) >= 75
    assert unseen_far >= 8  # the far cup was hidden: the tracker carried it across
    assert len(near) == 1 and len(far) == 1 and near != far


def test_3d_detections_and_instance_masks_agree_with_the_2d_ones(crossing):
    errors = []
    for item, d2, d3, image_msg in crossing["results"]:
        image = mask_array(image_msg)
        stamp = item.frame.stamp_ns
        for msg in (d2, image_msg):
            assert (stamp_ns(msg.header), msg.header.frame_id) == (stamp, item.frame.frame_id)
        assert (stamp_ns(d3.header), d3.header.frame_id) == (stamp, BASE)  # the base frame
        assert (image_msg.width, image_msg.height) == (item.frame.width, item.frame.height)
        ids_2d = [d.id for d in d2.detections]
        assert len(set(ids_2d)) == len(ids_2d)
        # every detection here has a mask with depth: each has a 3D box and mask pixels
        assert [d.id for d in d3.detections] == ids_2d
        assert {str(v) for v in np.unique(image)} - {"0"} == set(ids_2d)
        for det, box in zip(d2.detections, d3.detections, strict=True):
            v, u = np.nonzero(image == int(det.id))
            cx, cy = det.bbox.center.position.x, det.bbox.center.position.y
            half_w, half_h = det.bbox.size_x / 2, det.bbox.size_y / 2
            assert cx - half_w <= u.min() and u.max() < cx + half_w
            assert cy - half_h <= v.min() and v.max() < cy + half_h
            assert box.results[0].hypothesis.class_id == det.results[0].hypothesis.class_id
            assert box.results[0].hypothesis.score == pytest.approx(det.results[0].hypothesis.score)
            # no fitted pose in plain detection: stated, not a zero pose
            for hyp in (det.results[0], box.results[0]):
                assert list(hyp.pose.covariance) == [-1.0] * 36
                assert hyp.pose.pose.orientation.w == 1.0
            cup = owner_of(item.owner, image == int(det.id))
            centre, q = box.bbox.center.position, box.bbox.center.orientation
            # the box's axes are the camera's: its orientation is the camera's in the base
            assert [q.x, q.y, q.z, q.w] == pytest.approx(list(camera_pose()[1]), abs=1e-6)
            assert box.bbox.size.z > 0 and box.header.frame_id == BASE
            if cup is not None and item.occlusion[cup] < 0.05:
                error = np.array([centre.x, centre.y, centre.z]) - item.world[cup]
                errors.append(float(np.linalg.norm(error)))
    print(
        f"3D box centres (table frame): median {np.median(errors) * 1000:.1f} mm, max "
        f"{max(errors) * 1000:.1f} mm from the true centres ({len(errors)} unoccluded)"
    )
    assert len(errors) >= 150 and max(errors) < RADIUS  # the visible front: ~3 cm nearer


def test_find_mode_keeps_the_ids_and_states_what_it_has(crossing, ros_client, tracking_node):
    """With target_query the target has a fitted pose and a mask; the other candidate is a
    box (mask_source box): a 2D detection only, with no mask pixels and no 3D box."""
    camera, frames = crossing["camera"], crossing["frames"]
    last = crossing["results"][-1]
    before = {d.id for d in last[1].detections}
    results = ros_client.set_parameters(NODE, target_query="cylinder")
    assert results[0].successful, results[0].reason
    base = frames[-1].frame.stamp_ns
    try:
        item = frames[-1]
        d2, d3, image_msg = camera.run(item, base + 100_000_000, 60)
        if d2.detections and d2.detections[0].results[0].pose.covariance[0] < 0:
            # the parameter had not reached the worker for that frame: one more
            d2, d3, image_msg = camera.run(item, base + 200_000_000, 60)
    finally:
        ros_client.set_parameters(NODE, target_query="")
    image = mask_array(image_msg)
    target, *others = d2.detections
    assert target.id in before and {d.id for d in others} <= before
    hyp = target.results[0]
    assert list(hyp.pose.covariance) == [0.0] * 36  # a fitted pose
    assert 0.5 < hyp.pose.pose.position.z < 1.2
    assert [d.id for d in d3.detections] == [target.id]
    assert {str(v) for v in np.unique(image)} - {"0"} == {target.id}
    for det in others:
        assert list(det.results[0].pose.covariance) == [-1.0] * 36


def test_ids_start_again_after_deactivate(crossing, ros_client, tracking_node):
    camera, frames = crossing["camera"], crossing["frames"]
    assert ros_client.transition(NODE, TRANSITION_DEACTIVATE)
    assert ros_client.transition(NODE, TRANSITION_ACTIVATE)
    d2, _, _ = first_outputs(camera, frames[0], frames[-1].frame.stamp_ns + 1_000_000_000)
    assert sorted(d.id for d in d2.detections) == ["1", "2"]


def _box_iou(a: np.ndarray, b: np.ndarray) -> float:
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - iw * ih
    return iw * ih / union if union > 0 else 0.0


def test_replay_json_carries_the_same_track_ids(tmp_path, rclpy_ready, rendered):
    """A bag of the crossing (recorded by the node's BagRecorder, 16UC1 depth as a camera
    sends it) replayed without a query: each detection row has a track_id, one per cup."""
    from vlaskills.config import load_config
    from vlaskills.ros.bags import BagRecorder, frame_json, replay
    from vlaskills.ros.messages import header
    from vlaskills.ros.sample_camera import camera_info
    from vlaskills.runtime import Perception
    from vlaskills.sources.conversions import image_from_array

    frames = rendered[30:75]  # the crossing, the far cup hidden midway
    recorder = BagRecorder(tmp_path / "crossing", max_queue=1000)
    for item in frames:
        head = header(item.frame.stamp_ns, item.frame.frame_id)
        assert item.frame.depth is not None
        depth_mm = np.round(item.frame.depth * 1000).astype(np.uint16)
        recorder.write(f"{PREFIX}/color/camera_info", camera_info(item.frame, head))
        recorder.write(f"{PREFIX}/depth/image_raw", image_from_array(depth_mm, "16UC1", head))
        recorder.write(f"{PREFIX}/color/image_raw", image_from_array(item.frame.rgb, "rgb8", head))
    recorder.close()
    assert recorder.dropped == 0
    perception = Perception(load_config(None, ["detector.backend=depth_objects"]))
    rows = [
        frame_json(r, None)
        for r in replay(
            tmp_path / "crossing",
            perception,
            None,
            {},
            color_topic=f"{PREFIX}/color/image_raw",
            depth_topic=f"{PREFIX}/depth/image_raw",
            camera_info_topic=f"{PREFIX}/color/camera_info",
        )
    ]
    assert len(rows) == len(frames)
    ids = defaultdict(set)
    for item, row in zip(frames, rows, strict=True):
        assert row["stamp_ns"] == item.frame.stamp_ns
        for det in row["detections"]:
            assert isinstance(det["track_id"], int) and det["track_id"] > 0
            for cup in (NEAR, FAR):
                v, u = np.nonzero(item.owner == cup)
                if u.size == 0:
                    continue
                truth = np.array([u.min(), v.min(), u.max() + 1, v.max() + 1], float)
                if det["label"] == "cylinder" and _box_iou(np.array(det["bbox"]), truth) > 0.5:
                    ids[cup].add(det["track_id"])
    assert len(ids[NEAR]) == 1 and len(ids[FAR]) == 1 and ids[NEAR] != ids[FAR], dict(ids)
