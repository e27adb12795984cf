"""A moving camera: poses in target_frame come from /tf at each image's stamp.

A rig in this test process pans a camera about the vertical axis (10 degrees
amplitude, 6 s period: up to 10.5 deg/s) while it sways 3 cm sideways, and
publishes base_link → rig_camera_link on /tf at 50 Hz (stamp: now) plus the
static rig_camera_link → rig_camera_optical_frame on /tf_static. Each colour +
depth frame is ray cast (vlaskills.eval.render) from the camera's scripted pose
at that frame's stamp: a blue box on a table, both placed in base_link.

The node (its own process; target_frame:=base_link, the class-agnostic
depth_objects detector, the default u2netp segmenter) answers localize_pose
goals. Truth comes from the scene, never from the code under test: where the
pose says its position is the visible surface's centroid (``centre``
surface_centroid; the box fit falls back to it on this view), the truth is the
centroid of the box's visible pixels in the rendering (its own owner mask and
exact depth, the eval's ``visible_centroid``) carried into base_link with the
scripted camera pose at the image's stamp; where it says a fitted solid's
centre, the box's known centre in base_link. The pose must be within 5 mm of
it on every frame, and so must the surface centroid every pose keeps; with the
transform at the time the answer arrived instead, it would be off by more
(checked, so the test can fail). An image stamped before the TF history gives
TF_UNAVAILABLE and the node keeps serving.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from vlaskills.eval.raycast import Primitive, pixel_rays
from vlaskills.eval.render import Light, Material, render
from vlaskills.perception.geometry import rotation_to_quaternion
from vlaskills.types import CameraIntrinsics, Frame

NODE = "vlaskills_tf_moving"
ACTIONS = "/tf_moving"  # apart from the session's other skill node
TOPICS = "/rig"
BASE, BODY, OPTICAL_FRAME = "base_link", "rig_camera_link", "rig_camera_optical_frame"
K = CameraIntrinsics(307.5, 307.5, 159.5, 119.5, 320, 240)
PERIOD_S, YAW_DEG, SWAY_M, HEIGHT_M, PITCH_DEG = 6.0, 10.0, 0.03, 0.6, 35.0
TF_RATE_HZ, CAMERA_RATE_HZ = 50.0, 5.0
# optical axes (x right, y down, z forward) as columns in the body frame (x forward, z up)
OPTICAL_IN_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
BOX_CENTRE = np.array([0.85, 0.0, 0.04])  # base_link, resting on the table (z = 0)
BOX_SIZE = (0.12, 0.08, 0.08)
TOLERANCE_M = 0.005
S = 1_000_000_000


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class Trajectory:
    """The camera body's scripted pose in base_link, a function of the stamp."""

    def __init__(self, t0_ns: int) -> None:
        self.t0_ns = t0_ns

    def body(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray]:
        phase = 2 * math.pi * (stamp_ns - self.t0_ns) / S / PERIOD_S
        rotation = _rot_z(math.radians(YAW_DEG) * math.sin(phase)) @ _rot_y(math.radians(PITCH_DEG))
        return np.array([0.0, SWAY_M * math.sin(phase), HEIGHT_M]), rotation

    def yaw_deg(self, stamp_ns: int) -> float:
        return YAW_DEG * math.sin(2 * math.pi * (stamp_ns - self.t0_ns) / S / PERIOD_S)

    def optical(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of the optical frame in base_link."""
        p, r = self.body(stamp_ns)
        return p, r @ OPTICAL_IN_BODY


def render_view(trajectory: Trajectory, stamp_ns: int, rng: np.random.Generator):
    """The rendered frame at ``stamp_ns`` and the box's visible-surface centroid in base_link."""
    p, rc = trajectory.optical(stamp_ns)

    def placed(kind: str, centre, rotation, size) -> Primitive:
        return Primitive(kind, rc.T @ (np.asarray(centre) - p), rc.T @ rotation, np.asarray(size))

    table = placed("rectangle", (1.0, 0.0, 0.0), np.eye(3), (2.4, 1.6, 0.0))
    items = [
        (placed("box", BOX_CENTRE, _rot_z(0.3), BOX_SIZE), Material((0.1, 0.4, 0.85))),
        (table, Material((0.62, 0.45, 0.3))),
    ]
    rendering = render(items, K, Light(), rng)
    v, u = np.nonzero(rendering.mask(0))
    rays = pixel_rays(K, (0, K.height, 0, K.width))
    visible = (rays[v, u] * rendering.depth[v, u][:, None]).mean(axis=0)  # camera frame
    frame = Frame(rendering.rgb, rendering.depth.astype(np.float32), K, OPTICAL_FRAME, stamp_ns)
    return frame, visible


def _stamp(stamp_ns: int) -> Any:
    from builtin_interfaces.msg import Time

    return Time(sec=stamp_ns // S, nanosec=stamp_ns % S)


def _transform(parent: str, child: str, t, r, stamp_ns: int) -> Any:
    from geometry_msgs.msg import TransformStamped

    msg = TransformStamped()
    msg.header.frame_id, msg.child_frame_id = parent, child
    msg.header.stamp = _stamp(stamp_ns)
    tr, q = msg.transform.translation, msg.transform.rotation
    tr.x, tr.y, tr.z = (float(v) for v in t)
    q.x, q.y, q.z, q.w = rotation_to_quaternion(r)
    return msg


class Rig:
    """/tf at 50 Hz along the trajectory, /tf_static once, and rendered camera frames."""

    def __init__(self, client: Any) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import CameraInfo, Image
        from tf2_msgs.msg import TFMessage

        from vlaskills.ros.tf import tf_qos, tf_static_qos

        self.client = client
        self.clock = client.node.get_clock()
        self.trajectory = Trajectory(self.now())
        self.tf_pub = client.publisher(TFMessage, "/tf", tf_qos())
        self.static_pub = client.publisher(TFMessage, "/tf_static", tf_static_qos())
        qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        self.color_pub = client.publisher(Image, f"{TOPICS}/color/image_raw", qos)
        self.depth_pub = client.publisher(Image, f"{TOPICS}/depth/image_raw", qos)
        self.info_pub = client.publisher(CameraInfo, f"{TOPICS}/color/camera_info", qos)
        static = _transform(BODY, OPTICAL_FRAME, (0.0, 0.0, 0.0), OPTICAL_IN_BODY, 0)
        self.static_pub.publish(TFMessage(transforms=[static]))
        self.rng = np.random.default_rng(7)
        self.sent_tf = 0
        self.truths: dict[int, np.ndarray] = {}  # stamp → the visible centroid in base_link
        # added to the frames' stamps: the camera starts 30 s behind (a clock that lags),
        # as the first test needs (the node's synchroniser drops images older than one
        # it already paired, so no frame of today may come first), then catches up
        self.stamp_offset_ns = -30 * S
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._broadcast, daemon=True),
            threading.Thread(target=self._stream, daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def now(self) -> int:
        return int(self.clock.now().nanoseconds)

    def _broadcast(self) -> None:
        from tf2_msgs.msg import TFMessage

        period = 1.0 / TF_RATE_HZ
        next_at = time.monotonic()
        while not self._stop.is_set():
            stamp = self.now()
            p, r = self.trajectory.body(stamp)
            self.tf_pub.publish(TFMessage(transforms=[_transform(BASE, BODY, p, r, stamp)]))
            self.sent_tf += 1
            next_at += period
            self._stop.wait(max(0.0, next_at - time.monotonic()))

    def _stream(self) -> None:
        """Frames at CAMERA_RATE_HZ, each stamped 40 ms before it is sent (the exposure
        and driver latency of a real camera: /tf around that stamp has been sent)."""
        while not self._stop.wait(1.0 / CAMERA_RATE_HZ):
            stamp = self.now() - 40_000_000 + self.stamp_offset_ns
            self.truths[stamp] = self.publish_frame(stamp)

    def wait_for_frame(self, after_ns: int) -> int:
        """Until a frame stamped after ``after_ns`` has been sent; returns its stamp."""
        from tests.ros.rosutil import wait_until

        return int(
            wait_until(
                lambda: max((s for s in self.truths if s > after_ns), default=0), 10, "a frame"
            )
        )

    def publish_frame(self, stamp_ns: int) -> np.ndarray:
        """Render and send the frame at ``stamp_ns``; returns the truth in base_link."""
        from std_msgs.msg import Header

        from vlaskills.ros.sample_camera import camera_info
        from vlaskills.sources.conversions import image_from_array

        frame, visible = render_view(self.trajectory, stamp_ns, self.rng)
        head = Header(frame_id=OPTICAL_FRAME, stamp=_stamp(stamp_ns))
        self.info_pub.publish(camera_info(frame, head))
        assert frame.depth is not None
        self.depth_pub.publish(image_from_array(frame.depth, "32FC1", head))
        self.color_pub.publish(image_from_array(frame.rgb, "rgb8", head))
        p, rc = self.trajectory.optical(stamp_ns)
        return np.asarray(rc @ visible + p)

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(5)


@pytest.fixture(scope="module")
def rig(ros_client: Any) -> Iterator[Rig]:
    rig = Rig(ros_client)
    yield rig
    rig.close()


@pytest.fixture(scope="module")
def tf_node(rig: Rig, ros_client: Any) -> Iterator[Any]:
    from tests.ros.rosutil import start_node

    proc = start_node(
        NODE,
        f"color_topic:={TOPICS}/color/image_raw",
        f"depth_topic:={TOPICS}/depth/image_raw",
        f"camera_info_topic:={TOPICS}/color/camera_info",
        f"target_frame:={BASE}",
        "detector.backend:=depth_objects",
        "zoom.enabled:=false",
        "continuous.enabled:=false",
        f"action_namespace:={ACTIONS.strip('/')}",
    )
    try:
        ros_client.wait_for_node_ready(NODE, timeout=120)
        ros_client.action_client("localize_pose", ACTIONS)  # discovered before the first goal
        time.sleep(1.0)  # a few frames: the very first may come before any CameraInfo
    except AssertionError as exc:
        raise AssertionError(f"{exc}; the node's log:\n{proc.log()[-3000:]}") from None
    yield proc
    assert proc.alive(), f"the node died:\n{proc.log()[-3000:]}"
    assert proc.stop() == 0, proc.log()[-3000:]


def _localize(client: Any) -> tuple[int, Any]:
    goal = client.goal("localize_pose", query="box", timeout=10.0)
    status, result, _ = client.run_goal("localize_pose", goal, timeout=90, namespace=ACTIONS)
    return status, result


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * S + int(header.stamp.nanosec)


# runs first: the frame synchroniser drops images older than one it already paired
def test_an_image_older_than_the_tf_history_is_tf_unavailable(rig: Rig, tf_node: Any, ros_client):
    from action_msgs.msg import GoalStatus

    from tests.ros.rosutil import wait_until

    wait_until(lambda: rig.sent_tf > 25, 10, "the rig's /tf")
    # the node keeps 10 s (frames.tf_history) and started later: 30 s old is before it
    try:
        status, result = _localize(ros_client)
    finally:
        rig.stamp_offset_ns = 0  # the camera's clock catches up
    assert status == GoalStatus.STATUS_ABORTED, result.failure.message
    assert result.failure.code == "TF_UNAVAILABLE", result.failure.message
    old = _stamp_ns(result.header)
    assert old in rig.truths and old < rig.now() - 29 * S
    message = result.failure.message
    assert f"'{BODY}' in '{BASE}'" in message and "older than the transform history" in message
    failure = json.loads(result.result_json)["failure"]
    evidence = failure["evidence"]
    assert evidence["target_frame"] == BASE and evidence["source_frame"] == OPTICAL_FRAME
    assert evidence["stamp_ns"] == old and evidence["reason"] == "too_old"
    oldest, newest = evidence["available_ns"]
    assert old < oldest <= newest <= rig.now()
    assert failure["hints"] and failure["hints"][0]["action"] == "fix_input"
    assert tf_node.alive()


def test_poses_in_base_link_follow_the_panning_camera(rig: Rig, tf_node: Any, ros_client):
    from action_msgs.msg import GoalStatus

    rig.stamp_offset_ns = 0
    truths = rig.truths
    errors, surface_errors, stale_errors, yaws = [], [], [], []
    methods: list[str] = []
    for k in range(4):
        # spread the goals over the pan: each 0.55 period after the one before
        target = rig.trajectory.t0_ns + int((k * 0.55 + 0.1) * PERIOD_S * S)
        while target < rig.now():
            target += int(PERIOD_S * S)
        time.sleep((target - rig.now()) / S)
        rig.wait_for_frame(target - 40_000_000)
        status, result = _localize(ros_client)
        assert status == GoalStatus.STATUS_SUCCEEDED, (
            f"{result.failure.code}: {result.failure.message}\n{tf_node.log()[-2000:]}"
        )
        used = _stamp_ns(result.header)
        assert used in truths, "the answer names a frame the rig did not send"
        assert result.has_pose_in_base
        assert result.pose_in_base.pose.header.frame_id == BASE
        p = result.pose_in_base.pose.pose.position
        got = np.array([p.x, p.y, p.z])
        in_base = json.loads(result.result_json)["result"]["pose_in_base"]
        # which point the position is: the surface centroid, or a fitted solid's centre
        method = in_base.get("centre", "surface_centroid")
        truth = truths[used] if method == "surface_centroid" else BOX_CENTRE
        methods.append(method)
        errors.append(float(np.linalg.norm(got - truth)))
        if "surface_centroid" in in_base:  # always kept, carried into base_link too
            surface = np.array(in_base["surface_centroid"])
            surface_errors.append(float(np.linalg.norm(surface - truths[used])))
        yaws.append(rig.trajectory.yaw_deg(used))
        # the same camera-frame answer with the camera's pose when the answer came back
        c = result.pose.pose.pose.position
        p_now, r_now = rig.trajectory.optical(rig.now())
        stale = r_now @ np.array([c.x, c.y, c.z]) + p_now
        stale_errors.append(float(np.linalg.norm(stale - truth)))
    print(
        "centres:", methods, "errors mm:", [round(e * 1000, 2) for e in errors],
        "surface centroid errors mm:", [round(e * 1000, 2) for e in surface_errors],
        "with the answer-time pose:", [round(e * 1000, 1) for e in stale_errors],
        "yaw deg:", [round(y, 1) for y in yaws],
    )  # fmt: skip
    assert max(yaws) - min(yaws) > 8.0, yaws  # the camera really panned between frames
    assert max(errors) < TOLERANCE_M, (methods, errors)
    assert max(surface_errors, default=0.0) < TOLERANCE_M, surface_errors
    assert max(stale_errors) > 2 * TOLERANCE_M, stale_errors  # the stamp matters here
