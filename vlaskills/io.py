"""Checked reading of the files a person or planner names: caps, kinds and values.

Only regular files are read, and at most ``MAX_FRAME_FILE_BYTES`` (image or
depth) or ``MAX_TEXT_FILE_BYTES`` (a YAML config or tree spec, see
:func:`check_text_file`): a FIFO, a device (``/dev/zero``), a socket or a
directory is INVALID_INPUT, never a read that blocks or fills the memory.
An image whose header claims more than ``MAX_IMAGE_PIXELS`` is refused before
it is decoded (a decompression bomb: a few KiB of PNG claiming 100000x100000);
a text file must be UTF-8 YAML nested at most ``MAX_YAML_DEPTH`` levels;
intrinsics must be finite and in ``FOCAL_RANGE_PX`` / ``CENTRE_LIMIT_PX``.

Turning image, depth and intrinsics files into a Frame is
:mod:`vlaskills.sources.files` (``load_frame``, ``read_image``, ``read_depth``,
``parse_intrinsics``), which builds on this module.
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Sequence
from pathlib import Path

from .failures import InputError
from .hints import Hint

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
                hints=[
                    Hint.fix_input(
                        "pass the camera's calibrated focal lengths in pixels",
                        "intrinsics",
                    ),
                ],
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
                hints=[Hint.fix_input("pass the box in pixels of this image, x1,y1,x2,y2", "box")],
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
            hints=[Hint.fix_input(f"end the name with one of {', '.join(suffixes)}")],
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
                hints=[Hint.fix_input("pass a file saved on disk")],
            )
        if info.st_size > max_bytes:
            raise InputError(
                f"{what} file {_short(str(path))} has {info.st_size} bytes; "
                f"at most {max_bytes} are read",
                hints=[
                    Hint.fix_input(
                        f"pass a {what} file under {max_bytes // (1024 * 1024)} MiB",
                    ),
                ],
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
                hints=[Hint.fix_input("pass a YAML text file")],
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
                        hints=[
                            Hint.fix_input(
                                "a config or tree spec nests a few levels; check the file",
                            ),
                        ],
                    )
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
    except yaml.YAMLError:
        return  # the loader reports the syntax error with its position


def _short(text: str, limit: int = 200) -> str:
    return text if len(text) <= limit else text[:limit] + "…"


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a plain file"
