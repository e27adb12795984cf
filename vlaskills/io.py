"""Reading frames from files: images, depth maps and intrinsics strings.

Anything a camera or a person may hand us is converted, not refused:
grayscale, RGBA, palette and 16-bit images become HxWx3 uint8 RGB. What cannot
be used raises :class:`InputError` with the reason and the fix.

Only regular files are read, and at most ``MAX_FRAME_FILE_BYTES`` (image or
depth) or ``MAX_TEXT_FILE_BYTES`` (a YAML config or tree spec, see
:func:`check_text_file`): a FIFO, a device (``/dev/zero``), a socket or a
directory is INVALID_INPUT, never a read that blocks or fills the memory.
An image whose header claims more than ``MAX_IMAGE_PIXELS`` is refused before
it is decoded (a decompression bomb: a few KiB of PNG claiming 100000x100000);
a text file must be UTF-8 YAML nested at most ``MAX_YAML_DEPTH`` levels;
intrinsics must be finite and in ``FOCAL_RANGE_PX`` / ``CENTRE_LIMIT_PX``.
"""

from __future__ import annotations

import io
import math
import os
import stat
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .failures import FailureCode, InputError
from .types import CameraIntrinsics, Frame

__all__ = [
    "ANNOTATION_SUFFIXES",
    "CENTRE_LIMIT_PX",
    "FOCAL_RANGE_PX",
    "MAX_FRAME_FILE_BYTES",
    "MAX_IMAGE_PIXELS",
    "MAX_TEXT_FILE_BYTES",
    "MAX_YAML_DEPTH",
    "check_box_values",
    "check_intrinsics_values",
    "check_output_file",
    "check_text_file",
    "check_yaml_text",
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
# 50 MP: beyond any robot camera (a 4K frame is 8.3 MP); a frame this size is 150 MB as RGB.
MAX_IMAGE_PIXELS = 50_000_000
# Configs nest 3-4 levels and tree specs about a dozen; YAML's composer recurses per level.
MAX_YAML_DEPTH = 64
# Focal lengths in pixels (a 1 px focal length is a 180-degree lens on a 2 px sensor; 1e6 px
# a telescope) and principal-point coordinates: anything outside makes back-projection
# overflow or lose all precision.
FOCAL_RANGE_PX = (1e-2, 1e6)
CENTRE_LIMIT_PX = 1e6
# what --annotate can write (OpenCV's writers, by file extension)
ANNOTATION_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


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
            hints=["pass a PNG or JPEG file"],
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
                hints=["save the depth with numpy.save (one array, not savez)"],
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
                hints=["pass a 16-bit PNG in millimetres or a .npy in metres"],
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


def check_intrinsics_values(values: Sequence[object], what: str = "intrinsics") -> list[float]:
    """``[fx, fy, cx, cy]`` as floats, or InputError: 4 finite numbers, focal lengths in
    ``FOCAL_RANGE_PX`` and principal point within ``CENTRE_LIMIT_PX`` (JSON's 10**400
    or 1e308 focal lengths would overflow back-projection; 1e-300 divides to inf)."""
    if len(values) != 4:
        raise InputError(f"{what}: expected [fx, fy, cx, cy], 4 numbers, got {len(values)}")
    out: list[float] = []
    for name, value in zip(("fx", "fy", "cx", "cy"), values, strict=True):
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError, OverflowError):
            number = math.inf
        if isinstance(value, bool) or not math.isfinite(number):
            raise InputError(f"{what}: {name} must be a finite number, got {_short(str(value))}")
        out.append(number)
    low, high = FOCAL_RANGE_PX
    for name, number in zip(("fx", "fy"), out[:2], strict=True):
        if not low <= number <= high:
            raise InputError(
                f"{what}: {name} = {number:g} px is outside [{low:g}, {high:g}] px",
                hints=["pass the camera's calibrated focal lengths in pixels"],
            )
    for name, number in zip(("cx", "cy"), out[2:], strict=True):
        if abs(number) > CENTRE_LIMIT_PX:
            raise InputError(f"{what}: {name} = {number:g} px is beyond ±{CENTRE_LIMIT_PX:g} px")
    return out


def check_box_values(values: Sequence[object], what: str = "box") -> list[float]:
    """``[x1, y1, x2, y2]`` pixels as floats, or InputError: 4 finite numbers within
    ``CENTRE_LIMIT_PX`` of the origin (inf, 1e300 or 10**400 are not a box on a camera
    image, and would otherwise be clipped silently to the whole frame)."""
    if len(values) != 4:
        raise InputError(f"{what}: expected [x1, y1, x2, y2], 4 numbers, got {len(values)}")
    out: list[float] = []
    for value in values:
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError, OverflowError):
            number = math.inf
        if isinstance(value, bool) or not math.isfinite(number) or abs(number) > CENTRE_LIMIT_PX:
            raise InputError(
                f"{what}: expected 4 finite pixel coordinates within ±{CENTRE_LIMIT_PX:g}, "
                f"got {_short(str(value))}",
                hints=["pass the box in pixels of this image, x1,y1,x2,y2"],
            )
        out.append(number)
    return out


def check_output_file(
    path: str | Path, what: str, suffixes: Sequence[str] = ANNOTATION_SUFFIXES
) -> Path:
    """``path`` if a file can be written there, else InputError (before any work runs):
    a known extension, not a directory or device, in an existing writable folder."""
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise InputError(
            f"{what}: {_short(str(path))} has no known image extension",
            hints=[f"end the name with one of {', '.join(suffixes)}"],
        )
    try:
        info = os.stat(path)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise InputError(f"{what}: cannot write {_short(str(path))}: {exc.strerror}") from None
    if info is not None and not stat.S_ISREG(info.st_mode):
        kind = "a directory" if stat.S_ISDIR(info.st_mode) else _kind(info.st_mode)
        raise InputError(f"{what}: {_short(str(path))} is {kind}, not a file to write")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{what}: folder {_short(str(folder))} does not exist")
    if not os.access(folder, os.W_OK) or (info is not None and not os.access(path, os.W_OK)):
        raise InputError(f"{what}: cannot write {_short(str(path))} (permission denied)")
    return path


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
        raise InputError(f"{what} file {_short(str(path))} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} path {_short(str(path))} is a directory, not a file") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} file {_short(str(path))}: {exc.strerror}") from exc
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputError(f"{what} path {_short(str(path))} is a directory, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise InputError(
                f"{what} path {_short(str(path))} is {_kind(info.st_mode)}, not a regular file",
                hints=["pass a file saved on disk"],
            )
        if info.st_size > max_bytes:
            raise InputError(
                f"{what} file {_short(str(path))} has {info.st_size} bytes; "
                f"at most {max_bytes} are read",
                hints=[f"pass a {what} file under {max_bytes // (1024 * 1024)} MiB"],
            )
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=True) as handle:
            fd = -1
            data = handle.read(max_bytes + 1)  # a file that grows while read stops here too
    except OSError as exc:
        raise InputError(f"cannot read {what} file {_short(str(path))}: {exc.strerror}") from exc
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > max_bytes:
        raise InputError(f"{what} file {_short(str(path))} has more than {max_bytes} bytes")
    return data


def check_text_file(path: str | Path, what: str) -> None:
    """InputError unless ``path`` is a regular file of at most ``MAX_TEXT_FILE_BYTES``
    of UTF-8 YAML nested at most ``MAX_YAML_DEPTH`` levels (for a config or tree spec
    that another module then reads): binary data or ``[[[[...`` is a usage error,
    never a UnicodeDecodeError or RecursionError."""
    data = read_regular_file(path, what, MAX_TEXT_FILE_BYTES)
    check_yaml_text(data, f"{what} file {_short(str(path))}")


def check_yaml_text(data: bytes | str, what: str) -> None:
    """InputError unless ``data`` is UTF-8 text without NULs whose YAML nests at most
    ``MAX_YAML_DEPTH`` levels (YAML syntax errors are left to the loader to report)."""
    import yaml

    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(
                f"{what} is not UTF-8 text (byte {exc.start} is not); a binary file?",
                hints=["pass a YAML text file"],
            ) from None
    else:
        text = data
    if "\x00" in text:
        raise InputError(f"{what} holds a NUL character; a binary file?")
    depth = 0
    try:  # the event parser is a state machine: no recursion, whatever the nesting
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise InputError(
                        f"{what} nests deeper than {MAX_YAML_DEPTH} levels",
                        hints=["a config or tree spec nests a few levels; check the file"],
                    )
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
    except yaml.YAMLError:
        return  # the loader reports the syntax error with its position


def _short(text: str, limit: int = 200) -> str:
    return text if len(text) <= limit else text[:limit] + "…"


def _check_pixels(data: bytes, path: str | Path, what: str) -> None:
    """InputError when the image header claims more than ``MAX_IMAGE_PIXELS`` (read by
    Pillow from the header alone, nothing decoded); formats Pillow cannot identify are
    left to OpenCV, whose own guard raises what ``read_image`` turns into InputError."""
    from PIL import Image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # DecompressionBombWarning: we decide below
            with Image.open(io.BytesIO(data)) as header:
                width, height = header.size
        claimed = f"{width}x{height} pixels"
    except Image.DecompressionBombError:  # Pillow's own limit (~179 MP) is above ours
        width = height = MAX_IMAGE_PIXELS
        claimed = f"more than {2 * (Image.MAX_IMAGE_PIXELS or 0)} pixels"
    except Exception:
        return  # not a format Pillow knows: OpenCV decides
    if width * height > MAX_IMAGE_PIXELS:
        raise InputError(
            f"{what} file {_short(str(path))} claims {claimed}; at most "
            f"{MAX_IMAGE_PIXELS // 1_000_000} MP are decoded",
            hints=["pass a camera frame (resize large images first)"],
        )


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
        raise InputError(f"{what} file {_short(str(path))} is empty")
    return data
