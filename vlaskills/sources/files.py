"""Frames from files: colour images, depth maps and intrinsics strings.

Anything a camera or a person may hand us is converted, not refused:
grayscale, RGBA, palette and 16-bit images become HxWx3 uint8 RGB. What cannot
be used raises :class:`InputError` with the reason and the fix. Files are read
through :func:`vlaskills.io.read_regular_file` (regular files only, at most
``MAX_FRAME_FILE_BYTES``); an image whose header claims more than
``MAX_IMAGE_PIXELS`` is refused before it is decoded (a decompression bomb);
intrinsics must pass :func:`vlaskills.io.check_intrinsics_values`.

A file frame's ``source`` is ``"file:<path as passed>"`` and its ``stamp_ns`` the
image file's modification time.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path

import numpy as np

from ..failures import FailureCode, InputError
from ..hints import Hint
from ..io import MAX_FRAME_FILE_BYTES, MAX_IMAGE_PIXELS, check_intrinsics_values, read_regular_file
from ..types import CameraIntrinsics, Frame

__all__ = ["load_frame", "parse_intrinsics", "read_depth", "read_image"]


def read_image(path: str | Path) -> np.ndarray:
    """Any image file OpenCV reads → HxWx3 uint8 RGB."""
    import cv2

    data = _read_bytes(path, "image")
    _check_pixels(data, path, "image")
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:  # OpenCV's own size guard, or a header it cannot parse
        image = None
    if image is None:
        raise InputError(
            f"{_short(str(path))} is not an image OpenCV can decode",
            hints=[Hint.fix_input("pass a PNG or JPEG file", "image")],
        )
    if image.size == 0:
        raise InputError(f"{_short(str(path))} has zero size")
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
    raise InputError(f"{_short(str(path))}: unsupported image with {channels} channels")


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
        data = _read_bytes(path, "depth")
        if not data.startswith(b"\x93NUMPY"):  # a zip/.npz, a pickle or text named .npy
            raise InputError(
                f"{_short(str(path))} is not a .npy array file (no NumPy header)",
                hints=[
                    Hint.fix_input(
                        "save the depth with numpy.save (one array, not savez)",
                        "depth",
                    ),
                ],
            )
        try:  # from the bytes already read: the path is opened once, and checked
            depth = np.load(io.BytesIO(data), allow_pickle=False)
        except (ValueError, OSError, EOFError, MemoryError) as exc:
            raise InputError(f"{_short(str(path))} is not a readable .npy array: {exc}") from exc
        if not isinstance(depth, np.ndarray):
            raise InputError(f"{_short(str(path))} is not a single .npy array")
    else:
        import cv2

        data = _read_bytes(path, "depth")
        _check_pixels(data, path, "depth")
        try:
            depth = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_ANYDEPTH)
        except cv2.error:
            depth = None
        if depth is None:
            raise InputError(
                f"{_short(str(path))} is not a depth image OpenCV can decode",
                hints=[
                    Hint.fix_input(
                        "pass a 16-bit PNG in millimetres or a .npy in metres",
                        "depth",
                    ),
                ],
            )
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2 or depth.size == 0 or depth.size > MAX_IMAGE_PIXELS:
        raise InputError(
            f"{_short(str(path))}: expected a single-channel HxW depth map, got shape {depth.shape}"
        )
    if np.issubdtype(depth.dtype, np.integer):
        return depth.astype(np.float32) * np.float32(depth_scale)
    if np.issubdtype(depth.dtype, np.floating):
        return depth.astype(np.float32)
    raise InputError(f"{_short(str(path))}: depth of dtype {depth.dtype} is not numeric")


def parse_intrinsics(text: str, width: int, height: int) -> CameraIntrinsics:
    """``"fx,fy,cx,cy"`` (pixels) for an image of ``width`` x ``height``."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 4:
        raise InputError(
            f"--intrinsics: expected fx,fy,cx,cy (4 numbers), got {_short(repr(text))}"
        )
    check_intrinsics_values(values, "--intrinsics")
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
    source: str | None = None,
) -> Frame:
    """A Frame from files, checking that depth and intrinsics fit the image.

    The frame's ``source`` is ``"file:<image path as passed>"`` unless given; its
    ``stamp_ns`` is the image file's modification time (a file has no capture time;
    its mtime is when it was last written), 0 if that cannot be read.
    """
    rgb = read_image(image)
    try:
        stamp_ns = max(os.stat(image).st_mtime_ns, 0)
    except (OSError, ValueError):
        stamp_ns = 0
    height, width = rgb.shape[:2]
    depth_m = None
    if depth is not None:
        depth_m = read_depth(depth, depth_scale)
        if depth_m.shape != (height, width):
            raise InputError(
                f"depth is {depth_m.shape[1]}x{depth_m.shape[0]} but the image is "
                f"{width}x{height}; they must be registered to the same pixels",
                hints=[
                    Hint.fix_input(
                        "register the depth to the colour camera, or pass the matching pair",
                        "depth",
                    ),
                ],
            )
    k = None
    if isinstance(intrinsics, CameraIntrinsics):
        k = intrinsics
    elif intrinsics is not None:
        k = parse_intrinsics(intrinsics, width, height)
    if depth_m is not None and k is None:
        raise InputError(
            "depth was given without camera intrinsics; 3D needs fx,fy,cx,cy",
            hints=[Hint.fix_input("pass --intrinsics fx,fy,cx,cy", "intrinsics")],
            code=FailureCode.NO_CAMERA_INFO,
        )
    return Frame(
        rgb=rgb,
        depth=depth_m,
        intrinsics=k,
        frame_id=frame_id,
        stamp_ns=stamp_ns,
        source=f"file:{image}" if source is None else source,
    )


def _short(text: str, limit: int = 200) -> str:
    return text if len(text) <= limit else text[:limit] + "…"


def _check_pixels(data: bytes, path: str | Path, what: str) -> None:
    """InputError when the image header claims more than ``MAX_IMAGE_PIXELS``, nothing
    decoded: PNG and JPEG headers read by :mod:`.image_header`, others by Pillow;
    formats neither knows are left to OpenCV, whose own guard raises what
    ``read_image`` turns into InputError."""
    from .image_header import claimed_size

    size = claimed_size(data)
    claim = (size[0] * size[1], f"{size[0]}x{size[1]} pixels") if size else _pillow_claim(data)
    if claim is None:
        return  # not a format Pillow knows: OpenCV decides
    pixels, claimed = claim
    if pixels > MAX_IMAGE_PIXELS:
        raise InputError(
            f"{what} file {_short(str(path))} claims {claimed}; at most "
            f"{MAX_IMAGE_PIXELS // 1_000_000} MP are decoded",
            hints=[Hint.fix_input("pass a camera frame (resize large images first)", "image")],
        )


def _pillow_claim(data: bytes) -> tuple[int, str] | None:
    """The pixels a stream's header claims and their wording, by Pillow's header reader;
    None when Pillow cannot identify the stream."""
    from PIL import Image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # DecompressionBombWarning: we decide
            with Image.open(io.BytesIO(data)) as header:
                width, height = header.size
    except Image.DecompressionBombError:  # Pillow's own limit (~179 MP) is above ours
        return MAX_IMAGE_PIXELS + 1, f"more than {2 * (Image.MAX_IMAGE_PIXELS or 0)} pixels"
    except Exception:
        return None
    return width * height, f"{width}x{height} pixels"


def _read_bytes(path: str | Path, what: str) -> bytes:
    data = read_regular_file(path, what, MAX_FRAME_FILE_BYTES)
    if not data:
        raise InputError(f"{what} file {_short(str(path))} is empty")
    return data
