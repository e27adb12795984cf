"""Static transforms chained between frames, as /tf_static messages give them (pure Python:
the messages are duck-typed TFMessages fed to the node's TF buffer)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from vlaskills.perception.geometry import quaternion_to_rotation
from vlaskills.perception.tf_buffer import TfBuffer, TransformUnavailable, compose
from vlaskills.ros.tf import add_message


class StaticTfBuffer(TfBuffer):
    """The buffer fed as the node feeds it from /tf_static; add() raises the first problem."""

    def add(self, transforms):
        stored, problems = add_message(self, SimpleNamespace(transforms=transforms), static=True)
        if problems:
            raise ValueError(problems[0])
        return stored


def tf(parent, child, t=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.0)):
    return SimpleNamespace(
        header=SimpleNamespace(frame_id=parent, stamp=SimpleNamespace(sec=0, nanosec=0)),
        child_frame_id=child,
        transform=SimpleNamespace(
            translation=SimpleNamespace(x=t[0], y=t[1], z=t[2]),
            rotation=SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3]),
        ),
    )


OPTICAL = (-0.5, 0.5, -0.5, 0.5)  # optical frame (x right, y down, z forward) in a body frame
YAW_90 = (0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5))


def matrix(t, q):
    m = np.eye(4)
    m[:3, :3] = quaternion_to_rotation(q)
    m[:3, 3] = t
    return m


def test_chain_composes_parent_to_child():
    buffer = StaticTfBuffer()
    buffer.add([tf("base_link", "mast", (0.1, 0.0, 1.0), YAW_90)])
    buffer.add([tf("/mast", "camera_optical", (0.0, 0.2, 0.0), OPTICAL)])  # a leading / is ignored
    found = buffer.lookup("base_link", "camera_optical")
    assert found.parent == "base_link" and found.child == "camera_optical"
    expected = matrix((0.1, 0.0, 1.0), YAW_90) @ matrix((0.0, 0.2, 0.0), OPTICAL)
    assert np.allclose(found.matrix, expected, atol=1e-9)
    # the camera's z (forward) is the mast's x, yawed 90 degrees: base +y
    assert np.allclose(found.vector((0, 0, 1)), (0, 1, 0), atol=1e-9)
    assert np.allclose(found.point((0, 0, 0)), (0.1 - 0.2, 0.0, 1.0), atol=1e-9)


def test_lookup_across_siblings_and_the_inverse():
    buffer = StaticTfBuffer()
    buffer.add([tf("base", "left", (0, 0.5, 0)), tf("base", "right", (0, -0.5, 0), YAW_90)])
    left_in_right = buffer.lookup("right", "left")
    expected = np.linalg.inv(matrix((0, -0.5, 0), YAW_90)) @ matrix((0, 0.5, 0), (0, 0, 0, 1))
    assert np.allclose(left_in_right.matrix, expected, atol=1e-9)
    back = buffer.lookup("left", "right")
    assert np.allclose(back.matrix @ left_in_right.matrix, np.eye(4))
    assert buffer.frames == {"base", "left", "right"}


def test_unconnected_frames_are_refused():
    buffer = StaticTfBuffer()
    buffer.add([tf("base", "camera")])
    with pytest.raises(TransformUnavailable, match="'map'"):
        buffer.lookup("map", "camera")


def test_a_static_transform_holds_at_every_stamp_and_a_later_one_replaces_it():
    buffer = StaticTfBuffer()
    buffer.add([tf("base", "camera", (1, 0, 0))])
    for stamp in (0, 1, 10**18):
        assert buffer.lookup("base", "camera", stamp).translation == (1.0, 0.0, 0.0)
    buffer.add([tf("base", "camera", (2, 0, 0))])
    assert buffer.lookup("base", "camera", 5).translation == (2.0, 0.0, 0.0)


def test_a_bad_transform_in_a_message_does_not_drop_the_good_ones():
    buffer = TfBuffer()
    msg = SimpleNamespace(transforms=[tf("a", "a"), tf("base", "camera", (0, 1, 0))])
    stored, problems = add_message(buffer, msg, static=True)
    assert stored == 1 and len(problems) == 1 and "two frames" in problems[0]
    assert buffer.lookup("base", "camera").translation == (0.0, 1.0, 0.0)


@pytest.mark.parametrize(
    ("transform", "error"),
    [
        (tf("a", "a"), "two frames"),
        (tf("a", "b", q=(0, 0, 0, 2.0)), "unit quaternion"),
        (tf("b", "root"), "cycle"),
    ],
)
def test_bad_transforms_are_refused(transform, error):
    buffer = StaticTfBuffer()
    buffer.add([tf("root", "a"), tf("a", "b")])
    with pytest.raises(ValueError, match=error):
        buffer.add([transform])


def test_compose_checks_the_frames():
    buffer = StaticTfBuffer()
    buffer.add([tf("a", "b", (1, 0, 0)), tf("b", "c", (0, 1, 0))])
    ab, bc = buffer.lookup("a", "b"), buffer.lookup("b", "c")
    assert np.allclose(compose(ab, bc).translation, (1, 1, 0))
    with pytest.raises(ValueError, match="parent"):
        compose(bc, ab)
