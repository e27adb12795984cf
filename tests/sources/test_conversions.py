"""Image / CameraInfo ↔ numpy: every encoding, padding, byte order, and every bad message."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from vlaskills.failures import FailureCode, InputError
from vlaskills.sources.conversions import (
    camera_info_to_intrinsics,
    depth_from_image,
    image_to_array,
    rgb_from_image,
    stamp_to_nanoseconds,
)

RNG = np.random.default_rng(7)
RGB = RNG.integers(0, 256, (6, 5, 3), dtype=np.uint8)


def image(array: np.ndarray, encoding: str, pad: int = 0, big_endian: bool = False, **over):
    """A sensor_msgs/Image-shaped message (what rclpy and rosbags both give)."""
    a = array.astype(array.dtype.newbyteorder(">" if big_endian else "<"))
    rows = a.reshape(a.shape[0], -1).view(np.uint8)
    rows = np.concatenate([rows, np.zeros((rows.shape[0], pad), np.uint8)], axis=1)
    fields = dict(
        height=a.shape[0],
        width=a.shape[1],
        encoding=encoding,
        is_bigendian=int(big_endian),
        step=rows.shape[1],
        data=rows.tobytes(),
    )
    fields.update(over)
    return SimpleNamespace(**fields)


@pytest.mark.parametrize(
    ("encoding", "make"),
    [
        ("rgb8", lambda: RGB),
        ("bgr8", lambda: RGB[:, :, ::-1]),
        ("rgba8", lambda: np.dstack([RGB, np.full(RGB.shape[:2], 9, np.uint8)])),
        ("bgra8", lambda: np.dstack([RGB[:, :, ::-1], np.full(RGB.shape[:2], 9, np.uint8)])),
    ],
)
@pytest.mark.parametrize("pad", [0, 3])
def test_colour_encodings_give_rgb(encoding, make, pad):
    rgb = rgb_from_image(image(np.ascontiguousarray(make()), encoding, pad=pad))
    assert rgb.dtype == np.uint8 and rgb.flags.c_contiguous
    assert np.array_equal(rgb, RGB)


def test_mono8_is_repeated_to_three_channels():
    gray = RGB[:, :, 0].copy()
    rgb = rgb_from_image(image(gray, "mono8", pad=1))
    assert rgb.shape == (6, 5, 3) and all(np.array_equal(rgb[:, :, c], gray) for c in range(3))


@pytest.mark.parametrize("big_endian", [False, True])
@pytest.mark.parametrize("pad", [0, 4])
def test_depth_encodings_give_metres(big_endian, pad):
    mm = RNG.integers(0, 5000, (4, 7), dtype=np.uint16)
    metres = depth_from_image(image(mm, "16UC1", pad, big_endian), depth_scale=0.001)
    assert metres.dtype == np.float32 and np.allclose(metres, mm / 1000.0)
    floats = (mm / 1000.0).astype(np.float32)
    floats[0, 0] = np.nan
    out = depth_from_image(image(floats, "32FC1", pad, big_endian))
    assert np.array_equal(out, floats, equal_nan=True)
    assert image_to_array(image(floats, "32FC1", pad, big_endian)).dtype.isnative


@pytest.mark.parametrize(
    ("message", "reader", "error"),
    [
        (image(RGB, "rgb8", step=14), rgb_from_image, "shorter than a 5-pixel rgb8 row"),
        (image(RGB, "rgb8", data=b"\0" * 80), rgb_from_image, "needs 90"),
        (image(RGB, "rgb8", step=16), rgb_from_image, "needs 96"),
        (image(RGB, "yuv422"), rgb_from_image, "unsupported image encoding 'yuv422'"),
        (image(RGB, "rgb8", height=0, data=b""), rgb_from_image, "zero size"),
        (image(np.zeros((2, 2), np.uint16), "16UC1"), rgb_from_image, "colour image was expected"),
        (image(RGB, "rgb8"), depth_from_image, "unsupported depth encoding 'rgb8'"),
        (
            image(np.zeros((2, 3), np.uint16), "16UC1", step=7, data=b"\0" * 14),
            depth_from_image,
            "not a multiple",
        ),
    ],
)
def test_bad_images_are_refused_with_the_reason(message, reader, error):
    with pytest.raises(InputError, match=error):
        reader(message)


def test_depth_errors_carry_depth_invalid():
    with pytest.raises(InputError) as caught:
        depth_from_image(image(RGB, "bgr8"))
    assert caught.value.code is FailureCode.DEPTH_INVALID


def info(fx=500.0, fy=500.0, width=640, height=480, k=None):
    return SimpleNamespace(
        width=width, height=height, k=k if k is not None else [fx, 0, 320, 0, fy, 240, 0, 0, 1]
    )


def test_camera_info_to_intrinsics():
    k = camera_info_to_intrinsics(info(fx=610.5, fy=611.0))
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (610.5, 611.0, 320, 240, 640, 480)


@pytest.mark.parametrize(
    ("message", "error"),
    [
        (info(fx=0.0), "fx: expected a positive focal length"),
        (info(fy=float("nan")), "fy"),
        (info(width=0), "width"),
        (info(k=[1.0, 2.0]), "K has 2 values"),
    ],
)
def test_unusable_camera_info(message, error):
    with pytest.raises(InputError, match=error) as caught:
        camera_info_to_intrinsics(message)
    assert caught.value.code is FailureCode.NO_CAMERA_INFO


def test_stamps():
    stamp = SimpleNamespace(sec=1_700_000_000, nanosec=123_456_789)
    assert stamp_to_nanoseconds(stamp) == 1_700_000_000_123_456_789
