"""Several cameras in one node, and depth as real cameras deliver it (real rclpy processes).

One vlaskills_node started with config/ros_two_cameras.yaml serves two cameras at once:

- ``head``: colour 640x480 rgb8 with depth registered to it (32FC1 metres, exact
  depth of the colour pixels), CameraInfo frame ``head_color_optical_frame``;
- ``wrist``: the same colour image, with depth from a depth camera 25 mm beside the
  colour one and turned 2 degrees, at half the resolution (320x240, 16UC1 millimetres,
  its own CameraInfo in ``wrist_depth_optical_frame``), the depth → colour transform
  latched on /tf_static; the colour CameraInfo says ``camera_color_optical_frame``
  (a driver's default) and ``cameras.wrist.optical_frame`` names it.

Both scenes are rendered by the project's ray-caster, each depth image from its own
camera's pose and intrinsics (tests/sources/rgbd_scene.py): truth comes from the
scene. The object is found by the class-agnostic depth detector (depth_objects, the
query "box"). What must hold: a goal naming each camera returns that camera's name
and optical frame; the pose from the registered-in-the-node half-resolution depth is
the pose from registered depth within 5 mm; an unknown camera is INVALID_INPUT naming
the cameras, and the node keeps serving.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tests.ros.rosutil import start_node
from tests.sources.rgbd_scene import COLOR_K, DEPTH_K, DEPTH_TO_COLOR, render_views
from vlaskills.perception.geometry import rotation_to_quaternion
from vlaskills.ros.params import NODE_PARAMS, NodeSettings, camera_param_specs
from vlaskills.ros.sample_camera import intrinsics_info

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / "config" / "ros_two_cameras.yaml"
NODE = "vlaskills_cameras_node"
SUCCEEDED, ABORTED = 4, 6  # action_msgs/GoalStatus
FRAMES = {"head": "head_color_optical_frame", "wrist": "wrist_color_optical_frame"}
RATE_HZ = 4.0


def _file_parameters() -> dict[str, Any]:
    data = yaml.safe_load(PARAMS_FILE.read_text())
    return dict(data["vlaskills_node"]["ros__parameters"])


def test_the_two_camera_params_file_sets_only_declared_camera_parameters():
    """Pure: every key of config/ros_two_cameras.yaml is a node or camera parameter, and
    the settings built from it list both cameras with their own topics and frames."""
    params = _file_parameters()
    declared = {p.name for p in NODE_PARAMS}
    for name in params["cameras"]:
        declared |= {s.name for s in camera_param_specs(name)}
    assert set(params) <= declared, set(params) - declared
    values = {p.name: p.default for p in NODE_PARAMS} | {"overrides": []}
    for name in params["cameras"]:
        values |= {s.name: s.default for s in camera_param_specs(name)}
    values |= params
    settings = NodeSettings.from_values(values)
    head, wrist = settings.cameras
    assert (head.name, wrist.name) == ("head", "wrist")
    assert head.color_topic == "/head/color/image_raw" and not head.depth_camera_info_topic
    assert wrist.depth_camera_info_topic == "/wrist/depth/camera_info"
    assert wrist.optical_frame == FRAMES["wrist"]
    assert head.slop == wrist.slop == settings.slop  # shared pairing settings


@pytest.mark.parametrize(
    ("changes", "error"),
    [
        ({"cameras": ["head", "head"]}, "unique"),
        ({"cameras": ["head/left"]}, "letters, digits"),
        ({"cameras": ["head"], "cameras.head.color_topic": ""}, "cameras.head.color_topic"),
    ],
)
def test_bad_camera_lists_are_refused(changes, error):
    from vlaskills.failures import ConfigError

    values = {p.name: p.default for p in NODE_PARAMS} | {"overrides": []} | changes
    with pytest.raises(ConfigError, match=error):
        NodeSettings.from_values(values)


def test_without_cameras_the_single_camera_parameters_make_the_default_camera():
    values = {p.name: p.default for p in NODE_PARAMS} | {"overrides": []}
    (camera,) = NodeSettings.from_values(values).cameras
    assert camera.name == "default" and camera.color_topic == "/camera/color/image_raw"


# --- the callbacks alone (rclpy messages, no node) -------------------------------------
class Log:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, message: str) -> None:
        self.lines.append(message)


def _wrist_inputs(transforms: Any) -> tuple[Any, Log]:
    from vlaskills.ros.inputs import CameraInputs
    from vlaskills.ros.params import InputSettings

    settings = InputSettings(
        "/wrist/color/image_raw",
        "/wrist/depth/image_rect_raw",
        "/wrist/color/camera_info",
        depth_camera_info_topic="/wrist/depth/camera_info",
        optical_frame=FRAMES["wrist"],
        name="wrist",
    )
    log = Log()
    return CameraInputs(settings, log, transforms=transforms), log


def _feed(
    inputs: Any,
    depth_k: Any = DEPTH_K,
    encoding: str = "16UC1",
    stamp_ns: int = 1_700_000_000_000_000_000,
) -> Any:
    from std_msgs.msg import Header

    from vlaskills.ros.messages import header
    from vlaskills.sources.conversions import image_from_array

    views = render_views()
    head: Header = header(stamp_ns, "camera_color_optical_frame")
    depth_head: Header = header(stamp_ns, "wrist_depth_optical_frame")
    info = _camera_info(COLOR_K, "camera_color_optical_frame")
    info.header = head
    depth_info = _camera_info(depth_k, "wrist_depth_optical_frame")
    depth_info.header = depth_head
    inputs.on_info(info)
    inputs.on_depth_info(depth_info)
    if encoding == "16UC1":
        depth = np.round(views.depth * 1000.0).astype(np.uint16)  # millimetres
    else:
        depth = views.depth.astype(np.float32)  # 32FC1 metres
    inputs.on_depth(image_from_array(depth, encoding, depth_head))
    inputs.on_color(image_from_array(views.rgb, "rgb8", head))
    return views


def _tf_with_wrist() -> Any:
    from vlaskills.perception.tf_buffer import TfBuffer

    buffer = TfBuffer()
    rotation = rotation_to_quaternion(DEPTH_TO_COLOR[:3, :3])
    buffer.set_transform(
        FRAMES["wrist"], "wrist_depth_optical_frame", DEPTH_TO_COLOR[:3, 3], rotation, static=True
    )
    return buffer


@pytest.mark.parametrize("encoding", ["16UC1", "32FC1"])
def test_unregistered_depth_is_registered_before_the_frame_is_made(rclpy_ready, encoding):
    from vlaskills.sources.registration import register_depth

    inputs, log = _wrist_inputs(_tf_with_wrist())
    views = _feed(inputs, encoding=encoding)
    entry = inputs.slot.latest()
    assert entry is not None, log.lines
    frame = entry.value
    assert frame.frame_id == FRAMES["wrist"]  # the optical_frame parameter, not the driver's
    assert frame.depth.shape == (480, 640) and frame.intrinsics == COLOR_K
    metres = views.depth
    if encoding == "16UC1":
        metres = (np.round(views.depth * 1000.0) * np.float32(0.001)).astype(np.float32)
    expected = register_depth(metres, DEPTH_K, COLOR_K, DEPTH_TO_COLOR)
    np.testing.assert_allclose(frame.depth, expected, atol=1e-6)


def test_depth_without_its_transform_is_rejected_and_colour_still_serves(rclpy_ready):
    from vlaskills.perception.tf_buffer import TfBuffer

    inputs, _ = _wrist_inputs(TfBuffer())
    _feed(inputs)
    assert inputs.slot.latest() is None
    assert inputs.color_slot is not None and inputs.color_slot.latest() is not None
    problem = inputs.stats["depth"].last_problem
    assert "wrist_depth_optical_frame" in problem and FRAMES["wrist"] in problem
    assert "depth" in inputs.describe_missing(("color", "depth", "camera_info"))


def test_a_depth_camera_info_of_another_size_is_rejected(rclpy_ready):
    from tests.sources.rgbd_scene import half_resolution

    inputs, _ = _wrist_inputs(_tf_with_wrist())
    _feed(inputs, depth_k=half_resolution(DEPTH_K))
    assert inputs.slot.latest() is None
    assert "depth CameraInfo is for 160x120" in inputs.stats["depth_camera_info"].last_problem
    assert "depth_camera_info" in inputs.describe_missing(("color", "depth", "camera_info"))


# --- the live node ---------------------------------------------------------------------
def _camera_info(k: Any, frame_id: str) -> Any:
    from std_msgs.msg import Header

    return intrinsics_info(k, Header(frame_id=frame_id))


class TwoCameraRig:
    """Publishes both cameras' messages from the test's client node, stamped now, at
    RATE_HZ (a thread of its own), and latches the wrist's depth → colour transform."""

    def __init__(self, client: Any) -> None:
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import Header

        from vlaskills.ros.sample_camera import publish_static_transform
        from vlaskills.sources.conversions import image_from_array

        views = render_views()
        node = client.node
        depth_mm = np.round(views.depth * 1000.0).astype(np.uint16)  # 0 stays 0: no reading
        self.messages = [
            ("/head/color/camera_info", CameraInfo, _camera_info(COLOR_K, FRAMES["head"])),
            (
                "/head/aligned_depth_to_color/image_raw",
                Image,
                image_from_array(views.registered, "32FC1", Header(frame_id=FRAMES["head"])),
            ),
            (
                "/head/color/image_raw",
                Image,
                image_from_array(views.rgb, "rgb8", Header(frame_id=FRAMES["head"])),
            ),
            (
                "/wrist/color/camera_info",
                CameraInfo,
                _camera_info(COLOR_K, "camera_color_optical_frame"),
            ),
            (
                "/wrist/depth/camera_info",
                CameraInfo,
                _camera_info(DEPTH_K, "wrist_depth_optical_frame"),
            ),
            (
                "/wrist/depth/image_rect_raw",
                Image,
                image_from_array(depth_mm, "16UC1", Header(frame_id="wrist_depth_optical_frame")),
            ),
            (
                "/wrist/color/image_raw",
                Image,
                image_from_array(views.rgb, "rgb8", Header(frame_id="camera_color_optical_frame")),
            ),
        ]
        self.publishers = {
            topic: node.create_publisher(msg_type, topic, 2) for topic, msg_type, _ in self.messages
        }
        rotation = rotation_to_quaternion(DEPTH_TO_COLOR[:3, :3])
        self.tf_pub = publish_static_transform(
            node,
            FRAMES["wrist"],
            "wrist_depth_optical_frame",
            DEPTH_TO_COLOR[:3, 3],
            rotation,
        )
        self.node = node
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="two-camera-rig", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(1.0 / RATE_HZ):
            stamp = self.node.get_clock().now().to_msg()
            for topic, _, msg in self.messages:
                msg.header.stamp = stamp
                self.publishers[topic].publish(msg)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)


@pytest.fixture(scope="module")
def rig(ros_client: Any):
    rig = TwoCameraRig(ros_client)
    yield rig
    rig.stop()


@pytest.fixture(scope="module")
def cameras_node(rig: Any, ros_client: Any, tmp_path_factory: pytest.TempPathFactory):
    """The node on config/ros_two_cameras.yaml (its node name replaced by this one's)."""
    params = tmp_path_factory.mktemp("params") / "two_cameras.yaml"
    params.write_text(PARAMS_FILE.read_text().replace("\nvlaskills_node:\n", f"\n{NODE}:\n"))
    proc = start_node(
        NODE,
        "detector.backend:=depth_objects",  # class-agnostic: the rendered box is a "box"
        "segmenter.backend:=depth",
        "continuous.enabled:=false",
        "max_frame_age:=3.0",
        "frame_timeout:=10.0",
        "action_namespace:=cams",
        args=("--params-file", str(params)),
    )
    try:
        ros_client.wait_for_node_ready(NODE, timeout=120)
    except AssertionError as exc:
        raise AssertionError(f"{exc}; the node's log:\n{proc.log()[-3000:]}") from None
    yield proc
    assert proc.alive(), f"the node died:\n{proc.log()[-3000:]}"
    assert proc.stop() == 0, proc.log()[-3000:]


def _goal(client: Any, skill: str, camera: str, **fields: Any) -> tuple[int, Any]:
    # a frame after the goal: the first images may come before their CameraInfo
    goal = client.goal(skill, camera=camera, timeout=20.0, fresh_frame=True, **fields)
    status, result, _ = client.run_goal(skill, goal, timeout=120, namespace="/cams")
    return status, result


@pytest.fixture(scope="module")
def poses(cameras_node: Any, ros_client: Any) -> dict[str, Any]:
    """localize_pose "box" on each camera, one goal each."""
    out = {}
    for camera in ("head", "wrist"):
        status, result = _goal(ros_client, "localize_pose", camera, query="box")
        assert status == SUCCEEDED, (
            f"{camera}: {result.failure.code} {result.failure.message}\n"
            f"{cameras_node.log()[-3000:]}"
        )
        out[camera] = result
    return out


def test_a_goal_naming_each_camera_returns_that_cameras_frame(poses):
    for camera, result in poses.items():
        assert result.camera == camera
        assert result.header.frame_id == FRAMES[camera]
        assert result.pose.pose.header.frame_id == FRAMES[camera]


def test_unregistered_half_resolution_depth_gives_the_registered_pose_within_5_mm(poses):
    def position(result: Any) -> np.ndarray:
        p = result.pose.pose.pose.position
        return np.array([p.x, p.y, p.z])

    def quaternion(result: Any) -> np.ndarray:
        q = result.pose.pose.pose.orientation
        return np.array([q.x, q.y, q.z, q.w])

    gap = float(np.linalg.norm(position(poses["wrist"]) - position(poses["head"])))
    dot = abs(float(quaternion(poses["wrist"]) @ quaternion(poses["head"])))
    angle = math.degrees(2 * math.acos(min(1.0, dot)))
    print(f"registered vs registered-in-node pose: {gap * 1000:.2f} mm, {angle:.1f} deg")
    assert gap < 0.005
    assert angle < 10.0


def test_diagnostics_report_both_cameras_pairing_at_once(cameras_node, ros_client, poses):
    """Both cameras' inputs run side by side: each pairs frames, the wrist's depth with
    its own CameraInfo, and neither rejects anything once both CameraInfos arrived."""
    import json

    from diagnostic_msgs.msg import DiagnosticArray

    from tests.ros.rosutil import wait_until

    inbox = ros_client.subscribe(DiagnosticArray, "/diagnostics")

    def cameras() -> dict[str, Any] | None:
        for msg in reversed(inbox.snapshot()):
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name.startswith(NODE) and "cameras" in values:
                    return dict(json.loads(values["cameras"]))
        return None

    found = wait_until(cameras, 15, "diagnostics with both cameras")
    assert set(found) == {"head", "wrist"}
    for name, status in found.items():
        assert status["frames_synchronised"] > 0, (name, status)
    wrist = found["wrist"]["streams"]
    assert wrist["depth_camera_info"]["topic"] == "/wrist/depth/camera_info"
    assert wrist["depth_camera_info"]["received"] > 0
    assert "depth_camera_info" not in found["head"]["streams"]  # registered: none


def test_an_empty_camera_is_the_first_one(cameras_node, ros_client):
    status, result = _goal(ros_client, "find_object", "", query="box")
    assert status == SUCCEEDED, result.failure.message
    assert result.camera == "head" and result.header.frame_id == FRAMES["head"]


def test_an_unknown_camera_is_invalid_input_and_the_node_keeps_serving(cameras_node, ros_client):
    started = time.monotonic()
    status, result = _goal(ros_client, "find_object", "tail", query="box")
    assert status == ABORTED
    assert result.failure.code == "INVALID_INPUT"
    assert "'tail'" in result.failure.message
    assert "head" in result.failure.message and "wrist" in result.failure.message
    assert result.camera == ""
    assert time.monotonic() - started < 10  # refused at once, not after a frame wait
    status, result = _goal(ros_client, "find_object", "wrist", query="box")
    assert status == SUCCEEDED and result.camera == "wrist"
    assert cameras_node.alive()
