import numpy as np
import pytest

from vlaskills.types import CameraIntrinsics, Detections, Frame, Pose6D

RGB = np.zeros((4, 6, 3), np.uint8)
K = CameraIntrinsics(500.0, 500.0, 3.0, 2.0, 6, 4)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rgb": np.zeros((4, 6), np.uint8)}, "expected an HxWx3 uint8 array"),
        ({"rgb": np.zeros((4, 6, 3), np.float32)}, "expected an HxWx3 uint8 array"),
        ({"rgb": np.zeros((0, 6, 3), np.uint8)}, "expected a non-empty image"),
        ({"rgb": RGB, "depth": np.zeros((4, 6), np.float64)}, "expected a float32 array"),
        ({"rgb": RGB, "depth": np.zeros((3, 6), np.float32)}, "expected shape (4, 6)"),
        ({"rgb": RGB, "intrinsics": CameraIntrinsics(1, 1, 1, 1, 7, 4)}, "image size of 6x4"),
    ],
)
def test_frame_rejects_bad_shapes_with_expected_got(kwargs, message):
    with pytest.raises(ValueError, match="expected") as info:
        Frame(**kwargs)
    assert message in str(info.value)


def test_frame_accepts_valid_input():
    frame = Frame(rgb=RGB, depth=np.ones((4, 6), np.float32), intrinsics=K)
    assert (frame.width, frame.height) == (6, 4)
    assert (frame.stamp_ns, frame.stamp, frame.source) == (0, 0.0, "")


def test_frame_stamp_is_exact_nanoseconds_with_seconds_derived():
    ns = 1_700_000_000_123_456_789  # a float holds this only to ~0.2 us
    frame = Frame(rgb=RGB, stamp_ns=np.int64(ns), source="file:a.png")
    assert type(frame.stamp_ns) is int and frame.stamp_ns == ns
    assert frame.stamp == pytest.approx(ns * 1e-9) and frame.source == "file:a.png"
    with pytest.raises(AttributeError):
        frame.stamp = 1.0  # type: ignore[misc]  # read-only: derived from stamp_ns


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stamp_ns": -1}, "stamp_ns: expected integer nanoseconds >= 0"),
        ({"stamp_ns": 1.5}, "stamp_ns: expected integer nanoseconds >= 0"),
        ({"stamp_ns": True}, "stamp_ns: expected integer nanoseconds >= 0"),
        ({"source": None}, "source: expected a string"),
        ({"source": b"file:a.png"}, "source: expected a string"),
        ({"frame_id": 3}, "frame_id: expected a string"),
    ],
)
def test_frame_rejects_bad_stamp_and_source(kwargs, message):
    with pytest.raises(ValueError, match="expected") as info:
        Frame(rgb=RGB, **kwargs)
    assert message in str(info.value)


def test_intrinsics_from_matrix_and_camera_info_agree():
    k = [[525.0, 0, 319.5], [0, 526.0, 239.5], [0, 0, 1]]
    a = CameraIntrinsics.from_matrix(k, 640, 480)
    b = CameraIntrinsics.from_camera_info({"k": np.ravel(k).tolist(), "width": 640, "height": 480})
    assert a == b and a.fy == 526.0
    np.testing.assert_allclose(a.matrix, k)
    half = a.scaled(320, 240)
    assert (half.fx, half.cx, half.width) == (262.5, 159.75, 320)


@pytest.mark.parametrize(
    "args", [(0, 1, 1, 1, 2, 2), (1, float("nan"), 1, 1, 2, 2), (1, 1, 1, 1, 0, 2)]
)
def test_intrinsics_validation(args):
    with pytest.raises(ValueError, match="expected"):
        CameraIntrinsics(*args)


def test_detections_indexing_and_validation():
    dets = Detections(np.array([[0, 0, 2, 2], [1, 1, 3, 3]]), np.array([0.9, 0.2]), ("a", "b"))
    assert dets.xyxy.dtype == np.float32 and len(dets) == 2
    assert dets[dets.scores > 0.5].labels == ("a",)
    assert dets[np.array([1, 0])].labels == ("b", "a")
    assert len(Detections.empty()) == 0
    with pytest.raises(ValueError, match=r"xyxy: expected shape \(3, 4\)"):
        Detections(np.zeros((2, 4)), np.zeros(3), ("a", "b", "c"))
    with pytest.raises(ValueError, match="masks"):
        Detections(np.zeros((1, 4)), np.zeros(1), ("a",), np.zeros((1, 2, 2), np.uint8))


def test_pose_requires_unit_quaternion():
    Pose6D((0, 0, 1), (0, 0, 0, 1), "cam")
    with pytest.raises(ValueError, match="unit quaternion"):
        Pose6D((0, 0, 1), (0, 0, 0, 2), "cam")
    with pytest.raises(ValueError, match="finite"):
        Pose6D((0, float("inf"), 1), (0, 0, 0, 1), "cam")
