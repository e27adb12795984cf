"""The node's camera callbacks (no rclpy: rosbags messages have the same shape) make
Frames that say which image they are and when, to the nanosecond."""

from __future__ import annotations

import numpy as np
import pytest

from vlaskills.ros.inputs import CameraInputs
from vlaskills.ros.params import InputSettings

pytest.importorskip("rosbags", reason="rosbags is part of the ros extra")

T0 = 1_700_000_000_123_456_789  # ns: beyond what float seconds hold exactly
RGB = np.random.default_rng(3).integers(0, 256, (4, 6, 3), dtype=np.uint8)


class Log:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, message: str) -> None:
        self.lines.append(message)


def messages(stamp_ns: int):
    from vlaskills.sources.bags import typestore

    t = typestore().types
    sec, nanosec = divmod(stamp_ns, 10**9)
    head = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="cam"
    )

    def image(encoding: str, data: np.ndarray, step: int):
        return t["sensor_msgs/msg/Image"](
            header=head,
            height=4,
            width=6,
            encoding=encoding,
            is_bigendian=0,
            step=step,
            data=np.ascontiguousarray(data).view(np.uint8).reshape(-1),
        )

    return image("rgb8", RGB, 18), image("16UC1", np.full((4, 6), 1000, np.uint16), 12)


def test_live_frames_carry_the_header_stamp_and_name_the_topic_message():
    inputs = CameraInputs(InputSettings("/cam/color", "/cam/depth"), Log())
    for i in range(2):
        colour, depth = messages(T0 + i * 33_000_000)
        inputs.on_color(colour)
        inputs.on_depth(depth)
    entry = inputs.slot.latest()
    assert entry is not None
    frame = entry.value
    assert frame.stamp_ns == T0 + 33_000_000 and frame.source == "ros:1 (/cam/color)"
    assert frame.depth is not None and float(frame.depth[0, 0]) == pytest.approx(1.0)
    assert inputs.color_slot is not None
    alone = inputs.color_slot.latest()
    assert alone is not None and alone.value.depth is None
    assert (alone.value.stamp_ns, alone.value.source) == (frame.stamp_ns, frame.source)


def test_a_colour_image_stamped_before_the_epoch_is_rejected_not_a_crash():
    log = Log()
    inputs = CameraInputs(InputSettings("/cam/color"), log)
    colour, _ = messages(0)
    colour.header.stamp.sec = -5
    inputs.on_color(colour)
    assert inputs.slot.latest() is None and inputs.stats["color"].rejected == 1
    assert "before the epoch" in inputs.stats["color"].last_problem
