"""The camera's frame slot registers unregistered depth when a frame is read, once.

Pure Python (no rclpy): the register function here counts its calls and registers
by filling the colour image's size with the raw depth's mean, or refuses frames whose
stamp is odd (as a missing transform would).
"""

from __future__ import annotations

import threading

import numpy as np

from vlaskills.ros.frame_slot import FrameSlot, PendingFrame, RawDepth
from vlaskills.types import CameraIntrinsics, Frame

COLOUR = CameraIntrinsics(fx=500.0, fy=500.0, cx=32.0, cy=24.0, width=64, height=48)
DEPTH_K = CameraIntrinsics(fx=250.0, fy=250.0, cx=16.0, cy=12.0, width=32, height=24)


class Registrar:
    def __init__(self) -> None:
        self.calls: list[int] = []

    def __call__(self, pending: PendingFrame) -> Frame | None:
        self.calls.append(pending.stamp_ns)
        if pending.stamp_ns % 2:
            return None  # "no transform at this stamp"
        assert pending.raw is not None
        depth = np.full((48, 64), pending.raw.array.mean(), np.float32)
        return Frame(pending.rgb, depth, pending.intrinsics, pending.frame_id, pending.stamp_ns)


def pending(stamp_ns: int, metres: float = 1.0) -> PendingFrame:
    raw = RawDepth(np.full((24, 32), metres, np.float32), DEPTH_K, "depth_optical_frame")
    rgb = np.zeros((48, 64, 3), np.uint8)
    return PendingFrame(rgb, intrinsics=COLOUR, frame_id="colour", stamp_ns=stamp_ns, raw=raw)


def test_putting_registers_nothing_and_reads_register_once():
    register = Registrar()
    slot = FrameSlot(register)
    slot.put(pending(10, 2.0))
    assert register.calls == []  # the callbacks' side: stored only
    first = slot.latest()
    assert first is not None and first.value.depth is not None
    assert float(first.value.depth[0, 0]) == 2.0 and not isinstance(first.value, PendingFrame)
    again, peeked = slot.latest(), slot.peek()
    waited = slot.wait_newer(0, 0.0)
    assert again is not None and peeked is not None and waited is not None
    assert again.value is first.value is peeked.value is waited.value
    assert register.calls == [10]


def test_concurrent_readers_share_one_registration():
    register = Registrar()
    slot = FrameSlot(register)
    slot.put(pending(20))
    frames: list[Frame] = []

    def read() -> None:
        entry = slot.wait_newer(0, 1.0)
        assert entry is not None
        frames.append(entry.value)

    readers = [threading.Thread(target=read) for _ in range(4)]
    for reader in readers:
        reader.start()
    for reader in readers:
        reader.join(5)
    assert len(frames) == 4 and all(f is frames[0] for f in frames)
    assert register.calls == [20]


def test_a_frame_that_cannot_be_registered_is_skipped():
    register = Registrar()
    slot = FrameSlot(register)
    assert slot.latest() is None
    slot.put(pending(1))  # odd: refused
    assert slot.latest() is None and slot.newest_received() is None
    slot.put(pending(2, 3.0))
    good = slot.latest()
    assert good is not None and good.value.stamp_ns == 2
    slot.put(pending(3))  # refused: readers keep the frame that could be registered
    latest = slot.latest()
    assert latest is not None and latest.value is good.value
    assert slot.wait_newer(good.seq, 0.05) is None  # nothing newer that can be used
    slot.put(pending(4))
    newer = slot.wait_newer(good.seq, 1.0)
    assert newer is not None and newer.value.stamp_ns == 4
    assert register.calls == [1, 2, 3, 4]  # each frame once, the refused ones too


def test_frames_without_pending_depth_pass_through():
    register = Registrar()
    slot = FrameSlot(register)
    frame = Frame(np.zeros((48, 64, 3), np.uint8), stamp_ns=5)
    slot.put(frame)
    entry = slot.latest()
    assert entry is not None and entry.value is frame and register.calls == []


def test_the_camera_callbacks_store_raw_depth_and_the_read_registers_it(rclpy_ready):
    """On the node's inputs: after a pair's callbacks the slot holds the raw depth, not
    yet registered; the first read registers it, the second reuses that frame."""
    from tests.ros.test_ros_cameras import _feed, _tf_with_wrist, _wrist_inputs
    from vlaskills.ros.sync import LatestSlot

    inputs, log = _wrist_inputs(_tf_with_wrist())
    _feed(inputs)
    stored = LatestSlot.peek(inputs.slot)  # what the callbacks put, as they put it
    assert stored is not None and isinstance(stored.value, PendingFrame), log.lines
    assert stored.value.depth is None and stored.value.raw is not None
    assert stored.value.raw.array.shape == (240, 320)
    first, second = inputs.slot.latest(), inputs.slot.latest()
    assert first is not None and second is not None
    assert first.value.depth is not None and first.value.depth.shape == (480, 640)
    assert second.value is first.value
