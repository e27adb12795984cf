"""sensor_msgs Image / CameraInfo ↔ numpy and vlaskills types (cv_bridge is not on PyPI).

Reading works on anything shaped like the messages — rclpy messages and the
dataclasses rosbags deserialises alike (duck typing, no rclpy import), so the
ROS node, the bag reader (:mod:`vlaskills.sources.bags`: MCP bag cameras and
``vlaskills replay``) share one converter. Writing builds rclpy messages and
imports ``sensor_msgs`` lazily (only the node writes).

Encodings read:

=========  ===========================  ==================================
encoding   message layout               result
=========  ===========================  ==================================
rgb8       HxWx3 uint8 R, G, B          HxWx3 uint8 RGB
bgr8       HxWx3 uint8 B, G, R          HxWx3 uint8 RGB
rgba8      HxWx4 uint8                  HxWx3 uint8 RGB (alpha dropped)
bgra8      HxWx4 uint8                  HxWx3 uint8 RGB (alpha dropped)
mono8      HxW uint8                    HxWx3 uint8 RGB (gray repeated)
16UC1      HxW uint16 depth units       HxW float32 metres (× depth_scale)
32FC1      HxW float32 metres           HxW float32 metres
=========  ===========================  ==================================

A message whose ``step`` is shorter than a row, or whose ``data`` length is not
``step * height``, raises :class:`InputError` saying which; rows padded beyond
``width * pixel size`` (step larger) are accepted. ``is_bigendian`` is honoured.
Depth 0, NaN and inf mean "no reading".
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from ..failures import FailureCode, InputError
from ..hints import Hint
from ..types import CameraIntrinsics

__all__ = [
    "COLOR_ENCODINGS",
    "DEPTH_ENCODINGS",
    "camera_info_to_intrinsics",
    "depth_from_image",
    "image_from_array",
    "image_to_array",
    "rgb_from_image",
    "stamp_to_nanoseconds",
    "stamp_to_seconds",
]

# encoding → (dtype, channels)
_LAYOUT: dict[str, tuple[np.dtype, int]] = {
    "rgb8": (np.dtype(np.uint8), 3),
    "bgr8": (np.dtype(np.uint8), 3),
    "rgba8": (np.dtype(np.uint8), 4),
    "bgra8": (np.dtype(np.uint8), 4),
    "mono8": (np.dtype(np.uint8), 1),
    "16UC1": (np.dtype(np.uint16), 1),
    "32FC1": (np.dtype(np.float32), 1),
}
COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
DEPTH_ENCODINGS = ("16UC1", "32FC1")
_LITTLE_ENDIAN_HOST = sys.byteorder == "little"


def stamp_to_nanoseconds(stamp: Any) -> int:
    """builtin_interfaces/Time (``sec``, ``nanosec``) → integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_to_seconds(stamp: Any) -> float:
    """builtin_interfaces/Time → float seconds."""
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9


def _data_bytes(data: Any) -> np.ndarray:
    """The message's data field as a flat uint8 array, without a copy where possible."""
    if isinstance(data, np.ndarray):
        return data.view(np.uint8).reshape(-1)
    return np.frombuffer(data, dtype=np.uint8)


def image_to_array(msg: Any) -> np.ndarray:
    """A sensor_msgs/Image as an (H, W) or (H, W, C) array of its encoding's dtype (a view).

    Raises InputError for an unsupported encoding, a zero size, or a step/data size
    that disagrees with the width, height and encoding.
    """
    encoding = str(msg.encoding)
    if encoding not in _LAYOUT:
        raise InputError(
            f"unsupported image encoding '{encoding}'; expected one of {', '.join(_LAYOUT)}",
            hints=(
                Hint.fix_input(
                    "publish rgb8, bgr8 or mono8 colour and 16UC1 or 32FC1 depth",
                    "encoding",
                ),
            ),
        )
    dtype, channels = _LAYOUT[encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height <= 0 or width <= 0:
        raise InputError(f"image of zero size ({width}x{height})")
    row = width * channels * dtype.itemsize
    if step < row:
        raise InputError(
            f"image step {step} is shorter than a {width}-pixel {encoding} row ({row} bytes)"
        )
    data = _data_bytes(msg.data)
    if data.size != step * height:
        raise InputError(
            f"image data has {data.size} bytes; step {step} x height {height} needs {step * height}"
        )
    if step % dtype.itemsize:
        raise InputError(f"image step {step} is not a multiple of the {encoding} pixel size")
    rows = data.reshape(height, step)[:, :row]
    typed = dtype.newbyteorder(">" if msg.is_bigendian else "<") if dtype.itemsize > 1 else dtype
    array = np.ascontiguousarray(rows).view(typed).reshape(height, width, channels)
    if not typed.isnative:
        array = array.astype(dtype)  # to native byte order
    return array[:, :, 0] if channels == 1 else array


def rgb_from_image(msg: Any) -> np.ndarray:
    """A colour sensor_msgs/Image → HxWx3 uint8 RGB (a new, contiguous array)."""
    encoding = str(msg.encoding)
    if encoding in DEPTH_ENCODINGS:
        raise InputError(
            f"a colour image was expected, got encoding '{encoding}'",
            hints=(Hint.fix_input("check the colour and depth topic parameters"),),
        )
    array = image_to_array(msg)
    if encoding == "rgb8":
        return np.ascontiguousarray(array)
    if encoding == "bgr8":
        return np.ascontiguousarray(array[:, :, ::-1])
    if encoding == "rgba8":
        return np.ascontiguousarray(array[:, :, :3])
    if encoding == "bgra8":
        return np.ascontiguousarray(array[:, :, 2::-1])
    return np.ascontiguousarray(np.repeat(array[:, :, None], 3, axis=2))  # mono8


def depth_from_image(msg: Any, depth_scale: float = 0.001) -> np.ndarray:
    """A depth sensor_msgs/Image → HxW float32 metres (0 where there is no reading).

    16UC1 is multiplied by ``depth_scale`` (metres per unit: 0.001 for the ROS
    convention of millimetres); 32FC1 is taken as metres (REP-118).
    """
    encoding = str(msg.encoding)
    if encoding not in DEPTH_ENCODINGS:
        raise InputError(
            f"unsupported depth encoding '{encoding}'; expected 16UC1 (millimetres) or "
            "32FC1 (metres)",
            code=FailureCode.DEPTH_INVALID,
        )
    array = image_to_array(msg)
    if encoding == "16UC1":
        return array.astype(np.float32) * np.float32(depth_scale)
    return np.array(array, dtype=np.float32)  # a copy: the message buffer is not ours


def camera_info_to_intrinsics(msg: Any) -> CameraIntrinsics:
    """sensor_msgs/CameraInfo → CameraIntrinsics from K (pixels) and the image size.

    Raises InputError (NO_CAMERA_INFO) for a zero size or a non-positive focal length.
    Distortion is not applied: the colour image is taken as rectified.
    """
    k = np.asarray(msg.k, dtype=np.float64).reshape(-1)
    if k.size != 9:
        raise InputError(
            f"CameraInfo K has {k.size} values, expected 9", code=FailureCode.NO_CAMERA_INFO
        )
    try:
        return CameraIntrinsics.from_matrix(k, int(msg.width), int(msg.height))
    except ValueError as exc:
        raise InputError(
            f"unusable CameraInfo: {exc}",
            hints=(
                Hint.fix_input(
                    "calibrate the camera: K must hold fx, fy > 0 and the image size",
                    "camera_info",
                ),
            ),
            code=FailureCode.NO_CAMERA_INFO,
        ) from exc


def image_from_array(array: np.ndarray, encoding: str, header: Any = None) -> Any:
    """A numpy image → sensor_msgs/Image (rclpy). ``array`` must match ``encoding``.

    rgb8/bgr8: HxWx3 uint8; mono8: HxW uint8; 16UC1: HxW uint16; 32FC1: HxW float32.
    """
    from sensor_msgs.msg import Image

    if encoding not in _LAYOUT:
        raise ValueError(f"encoding: expected one of {', '.join(_LAYOUT)}, got {encoding!r}")
    dtype, channels = _LAYOUT[encoding]
    shape_ok = array.ndim == (2 if channels == 1 else 3) and (
        channels == 1 or array.shape[2] == channels
    )
    if array.dtype != dtype or not shape_ok:
        raise ValueError(
            f"array: expected {dtype} with {channels} channel(s) for {encoding}, "
            f"got {array.dtype} of shape {array.shape}"
        )
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = int(array.shape[0]), int(array.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0 if _LITTLE_ENDIAN_HOST else 1
    msg.step = int(array.shape[1] * channels * dtype.itemsize)
    # bytes, not the array: rclpy copies a numpy array element by element (~80 ms)
    msg.data = np.ascontiguousarray(array).tobytes()
    return msg
