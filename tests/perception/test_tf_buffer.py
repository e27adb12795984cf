"""The TF buffer: interpolation, chaining static and dynamic edges, refused extrapolation."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from vlaskills.failures import FailureCode
from vlaskills.hints import HintAction
from vlaskills.perception.geometry import quaternion_to_rotation
from vlaskills.perception.tf_buffer import TfBuffer, TransformUnavailable, compose, slerp
from vlaskills.types import Pose6D

S = 1_000_000_000  # nanoseconds per second
IDENTITY = (0.0, 0.0, 0.0, 1.0)
OPTICAL = (-0.5, 0.5, -0.5, 0.5)  # optical frame (x right, y down, z forward) in a body frame


def yaw(degrees: float) -> tuple[float, float, float, float]:
    half = math.radians(degrees) / 2
    return (0.0, 0.0, math.sin(half), math.cos(half))


def matrix(t, q):
    m = np.eye(4)
    m[:3, :3] = quaternion_to_rotation(q)
    m[:3, 3] = t
    return m


def test_midpoint_interpolates_translation_linearly_and_rotation_by_slerp():
    tf = TfBuffer()
    tf.set_transform("base", "cam", (0.0, 0.0, 1.0), yaw(0), 10 * S)
    tf.set_transform("base", "cam", (0.2, -0.4, 1.0), yaw(40), 11 * S)
    mid = tf.lookup("base", "cam", 10 * S + S // 2)
    assert np.allclose(mid.translation, (0.1, -0.2, 1.0), atol=1e-12)
    assert np.allclose(mid.rotation, yaw(20), atol=1e-12)
    quarter = tf.lookup("base", "cam", 10 * S + S // 4)
    assert np.allclose(quarter.translation, (0.05, -0.1, 1.0), atol=1e-12)
    assert np.allclose(quarter.rotation, yaw(10), atol=1e-12)
    # at a sample's own stamp: that sample exactly
    assert np.allclose(tf.lookup("base", "cam", 11 * S).rotation, yaw(40), atol=1e-12)


def test_slerp_of_a_quarter_turn_keeps_unit_length_and_constant_speed():
    a, b = yaw(0), yaw(90)
    for f in np.linspace(0, 1, 9):
        q = slerp(a, b, f)
        assert abs(np.linalg.norm(q) - 1) < 1e-12
        assert np.allclose(q, yaw(90 * f), atol=1e-12)  # the angle grows linearly
    # a rotation given as -q is the same rotation: the short way round, not 270 degrees
    minus_b = tuple(-v for v in b)
    assert np.allclose(np.abs(slerp(a, minus_b, 0.5)), np.abs(yaw(45)), atol=1e-12)
    # a plain lerp + normalise would give 45 deg at f=0.5 too, but not 22.5 at f=0.25
    lerp = np.asarray(a) + 0.25 * (np.asarray(b) - np.asarray(a))
    assert not np.allclose(lerp / np.linalg.norm(lerp), yaw(22.5), atol=1e-4)


def test_chain_of_static_and_dynamic_edges_at_one_stamp():
    tf = TfBuffer()
    tf.set_transform("base_link", "head", (0.1, 0.0, 1.0), IDENTITY, static=True)
    tf.set_transform("head", "camera", (0.0, 0.0, 0.1), yaw(0), 5 * S)
    tf.set_transform("head", "camera", (0.0, 0.0, 0.1), yaw(90), 6 * S)
    tf.set_transform("camera", "camera_optical", (0.0, 0.0, 0.0), OPTICAL, static=True)
    found = tf.lookup("base_link", "camera_optical", 5 * S + S // 2)
    assert (found.parent, found.child) == ("base_link", "camera_optical")
    expected = (
        matrix((0.1, 0.0, 1.0), IDENTITY)
        @ matrix((0.0, 0.0, 0.1), yaw(45))
        @ matrix((0, 0, 0), OPTICAL)
    )
    assert np.allclose(found.matrix, expected, atol=1e-12)
    # the optical axis (z) is the head's x turned 45 degrees about z
    assert np.allclose(found.vector((0, 0, 1)), (math.sqrt(0.5), math.sqrt(0.5), 0), atol=1e-12)
    # the inverse lookup and a sibling chain through the common ancestor
    back = tf.lookup("camera_optical", "base_link", 5 * S + S // 2)
    assert np.allclose(back.matrix @ found.matrix, np.eye(4), atol=1e-12)
    tf.set_transform("base_link", "wrist", (0.5, 0.0, 0.3), yaw(-90), static=True)
    across = tf.lookup("wrist", "camera_optical", 5 * S + S // 2)
    assert np.allclose(
        across.matrix, np.linalg.inv(matrix((0.5, 0, 0.3), yaw(-90))) @ expected, atol=1e-12
    )


def test_latest_is_the_newest_stamp_every_dynamic_edge_shares():
    tf = TfBuffer()
    tf.set_transform("base", "arm", (0, 0, 0), yaw(0), 1 * S)
    tf.set_transform("base", "arm", (1, 0, 0), yaw(0), 3 * S)
    tf.set_transform("arm", "hand", (0, 0, 0), yaw(0), 1 * S)
    tf.set_transform("arm", "hand", (0, 1, 0), yaw(0), 2 * S)
    latest = tf.lookup("base", "hand")  # at 2 s: the hand has nothing newer
    assert np.allclose(latest.translation, (0.5, 1.0, 0.0), atol=1e-12)


@pytest.mark.parametrize(
    ("stamp", "reason", "hint"),
    [
        (9 * S, "too_old", HintAction.FIX_INPUT),
        (12 * S, "too_new", HintAction.FIX_SETUP),
    ],
)
def test_extrapolation_is_refused_both_ways_with_the_range(stamp, reason, hint):
    tf = TfBuffer(tolerance_s=0.01)
    tf.set_transform("base_link", "cam", (0, 0, 0), yaw(0), 10 * S)
    tf.set_transform("base_link", "cam", (0, 0, 0), yaw(10), 11 * S)
    with pytest.raises(TransformUnavailable) as err:
        tf.lookup("base_link", "cam", stamp)
    exc = err.value
    assert exc.reason == reason and exc.available_ns == (10 * S, 11 * S)
    assert "'cam' in 'base_link'" in exc.message and f"{stamp / S:.3f} s" in exc.message
    assert "10.000 s .. 11.000 s" in exc.message
    failure = exc.to_failure()
    assert failure.code is FailureCode.TF_UNAVAILABLE
    assert failure.evidence["target_frame"] == "base_link"
    assert failure.evidence["source_frame"] == "cam"
    assert failure.evidence["stamp_ns"] == stamp
    assert failure.evidence["available_ns"] == [10 * S, 11 * S]
    assert failure.hints[0].action is hint
    # within the tolerance the nearest sample is held, beyond it refused
    assert np.allclose(tf.lookup("base_link", "cam", 11 * S + 5_000_000).rotation, yaw(10))
    assert not tf.can_transform("base_link", "cam", 11 * S + 20_000_000)


def test_unknown_and_unconnected_frames_are_refused():
    tf = TfBuffer()
    tf.set_transform("base", "camera", (0, 0, 0), IDENTITY, static=True)
    tf.set_transform("map", "odom", (0, 0, 0), IDENTITY, static=True)
    with pytest.raises(TransformUnavailable) as err:
        tf.lookup("base", "elbow")
    assert err.value.reason == "unknown_frame" and "'elbow'" in err.value.message
    with pytest.raises(TransformUnavailable) as err:
        tf.lookup("map", "camera")
    assert err.value.reason == "not_connected" and "'base'" in err.value.message
    assert tf.lookup("elbow", "elbow").matrix.tolist() == np.eye(4).tolist()


@pytest.mark.parametrize(
    ("parent", "child", "q", "error"),
    [
        ("a", "a", IDENTITY, "two frames"),
        ("a", "", IDENTITY, "two frames"),
        ("a", "b", (0, 0, 0, 2.0), "unit quaternion"),
        ("b", "root", IDENTITY, "cycle"),
        ("b", "a", IDENTITY, "cycle"),
    ],
)
def test_bad_transforms_and_cycles_are_refused(parent, child, q, error):
    tf = TfBuffer()
    tf.set_transform("root", "a", (0, 0, 0), IDENTITY, S)
    tf.set_transform("a", "b", (0, 0, 0), IDENTITY, S, static=True)
    with pytest.raises(ValueError, match=error):
        tf.set_transform(parent, child, (0, 0, 0), q, 2 * S)
    assert tf.frames == {"root", "a", "b"}  # nothing changed


def test_history_is_bounded_per_edge_and_out_of_order_samples_sort():
    tf = TfBuffer(history_s=2.0)
    for k in range(0, 101):  # 10 s at 10 Hz, then one late sample out of order
        tf.set_transform("base", "cam", (k / 10, 0, 0), IDENTITY, k * S // 10)
    (row,) = tf.status()
    assert row["newest_ns"] == 10 * S and row["oldest_ns"] == 8 * S and row["samples"] == 21
    with pytest.raises(TransformUnavailable, match="older than the transform history"):
        tf.lookup("base", "cam", 7 * S)
    tf.set_transform("base", "cam", (9.05, 0, 0), IDENTITY, 9 * S + S // 20)  # late, in the middle
    assert tf.lookup("base", "cam", 9 * S + S // 20).translation[0] == pytest.approx(9.05)
    assert tf.lookup("base", "cam", 9 * S + S // 40).translation[0] == pytest.approx(9.025)
    tf.set_transform("base", "cam", (0, 0, 0), IDENTITY, 3 * S)  # far older: pruned at once
    assert tf.status()[0]["oldest_ns"] == 8 * S


def test_a_lookup_waits_for_a_sample_newer_than_the_image():
    tf = TfBuffer()
    tf.set_transform("base", "cam", (0, 0, 0), IDENTITY, 1 * S)

    def later() -> None:
        time.sleep(0.05)
        tf.set_transform("base", "cam", (1, 0, 0), IDENTITY, 2 * S)

    threading.Thread(target=later).start()
    found = tf.lookup("base", "cam", 1 * S + S // 2, timeout=5.0)
    assert found.translation[0] == pytest.approx(0.5)
    with pytest.raises(TransformUnavailable):  # too old never heals: no wait
        started = time.monotonic()
        tf.lookup("base", "cam", 0, timeout=5.0)
    assert time.monotonic() - started < 1.0


def test_pose_and_point_helpers_and_compose():
    tf = TfBuffer()
    tf.set_transform("base", "cam", (1.0, 0.0, 0.5), yaw(90), static=True)
    pose = Pose6D((1.0, 0.0, 0.0), IDENTITY, "cam")
    moved = tf.transform_pose(pose, "base")
    assert moved.frame_id == "base"
    assert np.allclose(moved.position, (1.0, 1.0, 0.5), atol=1e-12)
    assert np.allclose(tf.transform_point((1, 0, 0), "cam", "base"), (1.0, 1.0, 0.5))
    ab = tf.lookup("base", "cam")
    tf.set_transform("cam", "tip", (0, 0, 1), IDENTITY, static=True)
    assert np.allclose(compose(ab, tf.lookup("cam", "tip")).matrix, tf.lookup("base", "tip").matrix)
    with pytest.raises(ValueError, match="parent"):
        compose(tf.lookup("cam", "tip"), ab)
