"""Real ROS 2 bags written with rosbags: a frame's colour, 16UC1 depth and CameraInfo."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from vlaskills.types import Frame

COLOUR, DEPTH, INFO = "/cam/color", "/cam/depth", "/cam/info"


def write_bag(
    path: Path,
    frame: Frame,
    images: Sequence[tuple[int | None, int | None]],
    *,
    infos: Sequence[tuple[int, tuple[int, int]]] | None = None,
    storage: str = "mcap",
    info_frame: str = "cam_optical",
    colour_encoding: str = "bgr8",
) -> None:
    """A bag of ``frame``: per ``(colour_ns, depth_ns)`` of ``images`` a colour image
    stamped ``colour_ns`` and its depth (16UC1 millimetres) stamped ``depth_ns`` (either
    None: not written); CameraInfo per
    ``(stamp_ns, (width, height))`` of ``infos`` (default: one at 1 ns of the frame's
    size). Each message's log time is its header stamp, as a recorder on the camera's
    clock writes it."""
    pytest.importorskip("rosbags", reason="rosbags is part of the ros extra")
    from rosbags.rosbag2 import StoragePlugin, Writer

    from vlaskills.sources.bags import typestore

    assert frame.depth is not None and frame.intrinsics is not None
    store = typestore()
    t = store.types
    h, w = frame.height, frame.width
    k = frame.intrinsics
    depth_mm = np.round(frame.depth * 1000).astype(np.uint16)
    colour = np.ascontiguousarray(frame.rgb[..., ::-1] if colour_encoding == "bgr8" else frame.rgb)

    def header(ns: int, frame_id: str):
        stamp = t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def image(ns: int, encoding: str, data: np.ndarray, step: int):
        return t["sensor_msgs/msg/Image"](
            header=header(ns, "cam_colour_frame"),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=step,
            data=np.ascontiguousarray(data).view(np.uint8).reshape(-1),
        )

    def info(ns: int, size: tuple[int, int]):
        return t["sensor_msgs/msg/CameraInfo"](
            header=header(ns, info_frame),
            width=size[0],
            height=size[1],
            distortion_model="plumb_bob",
            d=np.zeros(5),
            k=np.array([k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1.0]),
            r=np.eye(3).reshape(-1),
            p=np.zeros(12),
            binning_x=0,
            binning_y=0,
            roi=t["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        )

    messages: list[tuple[int, str, object]] = []
    for colour_ns, depth_ns in images:
        if colour_ns is not None:
            messages.append((colour_ns, COLOUR, image(colour_ns, colour_encoding, colour, w * 3)))
        if depth_ns is not None:
            messages.append((depth_ns, DEPTH, image(depth_ns, "16UC1", depth_mm, w * 2)))
    for ns, size in [(1, (w, h))] if infos is None else infos:
        messages.append((ns, INFO, info(ns, size)))
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    kinds = {COLOUR: "sensor_msgs/msg/Image", DEPTH: "sensor_msgs/msg/Image"}
    kinds[INFO] = "sensor_msgs/msg/CameraInfo"
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns = {
            topic: writer.add_connection(topic, kind, typestore=store)
            for topic, kind in kinds.items()
        }
        for ns, topic, msg in sorted(messages, key=lambda m: m[0]):
            writer.write(conns[topic], ns, store.serialize_cdr(msg, msg.__msgtype__))  # type: ignore[attr-defined]
