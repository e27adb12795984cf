"""Reading frames from files: images, depth maps and intrinsics strings.

Anything a camera or a person may hand us is converted, not refused:
grayscale, RGBA, palette and 16-bit images become HxWx3 uint8 RGB. What cannot
be used raises :class:`InputError` with the reason and the fix.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .failures import FailureCode, InputError
from .types import CameraIntrinsics, Frame

__all__ = ["load_frame", "parse_intrinsics", "read_depth", "read_image"]


def read_image(path: str | Path) -> np.ndarray:
    """Any image file OpenCV reads → HxWx3 uint8 RGB."""
    import cv2

    data = _read_bytes(path, "image")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(
            f"{path} is not an image OpenCV can decode", hints=["pass a PNG or JPEG file"]
        )
    if image.size == 0:
        raise InputError(f"{path} has zero size")
    if image.dtype == np.uint16:  # 16-bit colour or gray: keep the top 8 bits of range
        image = (np.asarray(image, dtype=np.uint16) >> 8).astype(np.uint8)
    elif image.dtype != np.uint8:
        lo, hi = float(np.nanmin(image)), float(np.nanmax(image))  # float images: stretch
        image = ((image - lo) * (255.0 / max(hi - lo, 1e-12))).astype(np.uint8)
    if image.ndim == 2:
        return np.ascontiguousarray(np.repeat(image[:, :, None], 3, axis=2))
    channels = image.shape[2]
    if channels == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    if channels == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    if channels == 1:
        return np.ascontiguousarray(np.repeat(image, 3, axis=2))
    raise InputError(f"{path}: unsupported image with {channels} channels")


def read_depth(path: str | Path, depth_scale: float = 0.001) -> np.ndarray:
    """A depth map → HxW float32 metres; 0 marks pixels without a reading.

    16-bit PNG (or other integer images) are multiplied by ``depth_scale``
    (0.001 for millimetres); ``.npy`` files hold float metres (or integers,
    scaled like PNGs). NaN and inf are kept as "no reading" markers for the
    pose code to reject.
    """
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise InputError(f"--depth-scale: expected a positive number, got {depth_scale}")
    path = Path(path)
    if path.suffix.lower() == ".npy":
        _read_bytes(path, "depth")
        try:
            depth = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise InputError(f"{path} is not a readable .npy array: {exc}") from exc
    else:
        import cv2

        data = _read_bytes(path, "depth")
        depth = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_ANYDEPTH)
        if depth is None:
            raise InputError(
                f"{path} is not a depth image OpenCV can decode",
                hints=["pass a 16-bit PNG in millimetres or a .npy in metres"],
            )
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2 or depth.size == 0:
        raise InputError(
            f"{path}: expected a single-channel HxW depth map, got shape {depth.shape}"
        )
    if np.issubdtype(depth.dtype, np.integer):
        return depth.astype(np.float32) * np.float32(depth_scale)
    if np.issubdtype(depth.dtype, np.floating):
        return depth.astype(np.float32)
    raise InputError(f"{path}: depth of dtype {depth.dtype} is not numeric")


def parse_intrinsics(text: str, width: int, height: int) -> CameraIntrinsics:
    """``"fx,fy,cx,cy"`` (pixels) for an image of ``width`` x ``height``."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 4:
        raise InputError(f"--intrinsics: expected fx,fy,cx,cy (4 numbers), got {text!r}")
    try:
        fx, fy, cx, cy = values
        return CameraIntrinsics(fx, fy, cx, cy, width=width, height=height)
    except ValueError as exc:
        raise InputError(f"--intrinsics: {exc}") from exc


def load_frame(
    image: str | Path,
    depth: str | Path | None = None,
    intrinsics: str | CameraIntrinsics | None = None,
    depth_scale: float = 0.001,
    frame_id: str = "camera_color_optical_frame",
) -> Frame:
    """A Frame from files, checking that depth and intrinsics fit the image."""
    rgb = read_image(image)
    height, width = rgb.shape[:2]
    depth_m = None
    if depth is not None:
        depth_m = read_depth(depth, depth_scale)
        if depth_m.shape != (height, width):
            raise InputError(
                f"depth is {depth_m.shape[1]}x{depth_m.shape[0]} but the image is "
                f"{width}x{height}; they must be registered to the same pixels",
                hints=["register the depth to the colour camera, or pass the matching pair"],
            )
    k = None
    if isinstance(intrinsics, CameraIntrinsics):
        k = intrinsics
    elif intrinsics is not None:
        k = parse_intrinsics(intrinsics, width, height)
    if depth_m is not None and k is None:
        raise InputError(
            "depth was given without camera intrinsics; 3D needs fx,fy,cx,cy",
            hints=["pass --intrinsics fx,fy,cx,cy"],
            code=FailureCode.NO_CAMERA_INFO,
        )
    return Frame(rgb=rgb, depth=depth_m, intrinsics=k, frame_id=frame_id)


def _read_bytes(path: str | Path, what: str) -> bytes:
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{what} file {path} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} path {path} is a directory, not a file") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} file {path}: {exc.strerror}") from exc
    if not data:
        raise InputError(f"{what} file {path} is empty")
    return data
