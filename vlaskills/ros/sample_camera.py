"""A camera that replays a real RGB-D frame: ``python -m vlaskills.ros.sample_camera``.

Publishes the Middlebury 2014 motorcycle frame (640x480, ground-truth depth and
calibration; :func:`vlaskills.samples.sample_frame`) as a camera driver would:
colour ``sensor_msgs/Image`` (rgb8 or bgr8), registered depth (32FC1 metres or
16UC1 millimetres) and ``CameraInfo``, all with the same header stamp (now) and
frame ``camera_color_optical_frame``, at ``--rate`` Hz; optionally a static
camera → base transform on /tf_static. For demos without a camera, the tests
and the benchmark.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..sources.conversions import image_from_array
from ..types import CameraIntrinsics, Frame

__all__ = ["SampleCamera", "camera_info", "intrinsics_info", "main"]

FRAME_ID = "camera_color_optical_frame"


def camera_info(frame: Frame, head: Any) -> Any:
    """sensor_msgs/CameraInfo for ``frame``'s intrinsics (plumb bob, no distortion)."""
    if frame.intrinsics is None:
        raise ValueError("camera_info: expected a frame with intrinsics, got None")
    return intrinsics_info(frame.intrinsics, head)


def intrinsics_info(k: CameraIntrinsics, head: Any) -> Any:
    """sensor_msgs/CameraInfo for pinhole intrinsics ``k`` (plumb bob, no distortion)."""
    from sensor_msgs.msg import CameraInfo

    info = CameraInfo()
    info.header = head
    info.width, info.height = k.width, k.height
    info.distortion_model = "plumb_bob"
    info.d = [0.0] * 5
    info.k = [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return info


class SampleCamera:
    """Publishers and prebuilt messages; ``publish()`` stamps them now and sends them."""

    def __init__(
        self,
        node: Any,
        frame: Frame,
        prefix: str = "/camera",
        color_encoding: str = "rgb8",
        depth_encoding: str = "32FC1",
        reliable: bool = True,
    ) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import Header

        qos = QoSProfile(
            depth=5,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        )
        self.node = node
        head = Header(frame_id=FRAME_ID)
        rgb = frame.rgb if color_encoding == "rgb8" else np.ascontiguousarray(frame.rgb[:, :, ::-1])
        self.color = image_from_array(rgb, color_encoding, head)
        self.depth = None
        if frame.depth is not None:
            depth = frame.depth
            if depth_encoding == "16UC1":
                depth = np.round(np.nan_to_num(depth, posinf=0.0) * 1000).astype(np.uint16)
            self.depth = image_from_array(depth, depth_encoding, head)
        self.info = camera_info(frame, head) if frame.intrinsics is not None else None
        self.color_pub = node.create_publisher(Image, f"{prefix}/color/image_raw", qos)
        self.depth_pub = node.create_publisher(
            Image, f"{prefix}/aligned_depth_to_color/image_raw", qos
        )
        self.info_pub = node.create_publisher(CameraInfo, f"{prefix}/color/camera_info", qos)
        self.sent = 0

    def publish(self, stamp: Any = None) -> Any:
        """Send colour, depth and CameraInfo with one stamp (default: now); returns it."""
        stamp = stamp or self.node.get_clock().now().to_msg()
        for msg, pub in (
            (self.info, self.info_pub),
            (self.depth, self.depth_pub),
            (self.color, self.color_pub),
        ):
            if msg is not None:
                msg.header.stamp = stamp
                pub.publish(msg)
        self.sent += 1
        return stamp


def publish_static_transform(
    node: Any, parent: str, child: str, translation: Sequence[float], rotation: Sequence[float]
) -> Any:
    """Latch one transform on /tf_static (transient local, as tf2's static broadcaster)."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    from .tf import tf_static_qos

    pub = node.create_publisher(TFMessage, "/tf_static", tf_static_qos())
    t = TransformStamped()
    t.header.stamp = node.get_clock().now().to_msg()
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (
        float(v) for v in translation
    )
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in rotation)
    pub.publish(TFMessage(transforms=[t]))
    return pub


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vlaskills.ros.sample_camera")
    parser.add_argument("--rate", type=float, default=10.0, help="Hz")
    parser.add_argument("--count", type=int, default=0, help="frames to send (0: forever)")
    parser.add_argument("--prefix", default="/camera", help="topic prefix")
    parser.add_argument("--color-encoding", choices=["rgb8", "bgr8"], default="rgb8")
    parser.add_argument("--depth-encoding", choices=["32FC1", "16UC1"], default="32FC1")
    parser.add_argument("--best-effort", action="store_true", help="best-effort publishers")
    parser.add_argument("--no-depth", action="store_true")
    parser.add_argument("--base-frame", default="", help="also latch camera -> BASE on /tf_static")
    parser.add_argument("--translation", default="0,0,0", help="x,y,z m of the camera in base")
    parser.add_argument("--rotation", default="0,0,0,1", help="qx,qy,qz,qw of the camera")
    parser.add_argument("--localhost", action="store_true", help="keep DDS on the loopback")
    args = parser.parse_args(argv)
    if args.localhost:
        from .env import localhost_env

        localhost_env()
    import dataclasses

    import rclpy
    from rclpy.executors import ExternalShutdownException

    from ..samples import sample_frame

    frame = sample_frame()[0]
    if args.no_depth:
        frame = dataclasses.replace(frame, depth=None)
    rclpy.init()
    node = rclpy.create_node("vlaskills_sample_camera")
    camera = SampleCamera(
        node, frame, args.prefix, args.color_encoding, args.depth_encoding, not args.best_effort
    )
    if args.base_frame:
        translation = [float(v) for v in args.translation.split(",")]
        rotation = [float(v) for v in args.rotation.split(",")]
        publish_static_transform(node, args.base_frame, FRAME_ID, translation, rotation)
    period = 1.0 / args.rate
    next_time = time.monotonic()
    try:
        while rclpy.ok() and (args.count <= 0 or camera.sent < args.count):
            camera.publish()
            next_time += period
            time.sleep(max(0.0, next_time - time.monotonic()))
        time.sleep(0.5)  # let the last messages and /tf_static reach late subscribers
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"sent {camera.sent} frames", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
