"""Reading frames from files: images, depth maps and intrinsics strings.

Anything a camera or a person may hand us is converted, not refused:
grayscale, RGBA, palette and 16-bit images become HxWx3 uint8 RGB. What cannot
be used raises :class:`InputError` with the reason and the fix.

Only regular files are read, and at most ``MAX_FRAME_FILE_BYTES`` (image or
depth) or ``MAX_TEXT_FILE_BYTES`` (a YAML config or tree spec, see
:func:`check_text_file`): a FIFO, a device (``/dev/zero``), a socket or a
directory is INVALID_INPUT, never a read that blocks or fills the memory.
"""

from __future__ import annotations

import io
import os
import stat
from pathlib import Path

import numpy as np

from .failures import FailureCode, InputError
from .types import CameraIntrinsics, Frame

__all__ = [
    "MAX_FRAME_FILE_BYTES",
    "MAX_TEXT_FILE_BYTES",
    "check_text_file",
    "load_frame",
    "parse_intrinsics",
    "read_depth",
    "read_image",
    "read_regular_file",
]

# A 4K 16-bit PNG depth map is about 16 MiB and a 4K float32 .npy 32 MiB; 128 MiB leaves
# room for any camera frame and stops a stray multi-GiB file before it is read.
MAX_FRAME_FILE_BYTES = 128 * 1024 * 1024
# Configs and tree specs are a few KiB of YAML.
MAX_TEXT_FILE_BYTES = 1024 * 1024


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
        data = _read_bytes(path, "depth")
        try:  # from the bytes already read: the path is opened once, and checked
            depth = np.load(io.BytesIO(data), allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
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


def read_regular_file(path: str | Path, what: str, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    A FIFO or a device is refused before anything is read (it is opened
    non-blocking, then checked), so neither blocks nor streams forever.
    Raises InputError for a missing, special, oversized or unreadable file.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(f"{what} file {path} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} path {path} is a directory, not a file") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} file {path}: {exc.strerror}") from exc
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputError(f"{what} path {path} is a directory, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise InputError(
                f"{what} path {path} is {_kind(info.st_mode)}, not a regular file",
                hints=["pass a file saved on disk"],
            )
        if info.st_size > max_bytes:
            raise InputError(
                f"{what} file {path} has {info.st_size} bytes; at most {max_bytes} are read",
                hints=[f"pass a {what} file under {max_bytes // (1024 * 1024)} MiB"],
            )
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=True) as handle:
            fd = -1
            data = handle.read(max_bytes + 1)  # a file that grows while read stops here too
    except OSError as exc:
        raise InputError(f"cannot read {what} file {path}: {exc.strerror}") from exc
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > max_bytes:
        raise InputError(f"{what} file {path} has more than {max_bytes} bytes")
    return data


def check_text_file(path: str | Path, what: str) -> None:
    """InputError unless ``path`` is a regular file of at most ``MAX_TEXT_FILE_BYTES``
    (for a config or tree spec that another module then reads)."""
    read_regular_file(path, what, MAX_TEXT_FILE_BYTES)


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a plain file"


def _read_bytes(path: str | Path, what: str) -> bytes:
    data = read_regular_file(path, what, MAX_FRAME_FILE_BYTES)
    if not data:
        raise InputError(f"{what} file {Path(path)} is empty")
    return data
