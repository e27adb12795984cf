"""vlaskills.io (and the frame files read through it) refuse what they cannot use as
INVALID_INPUT, before decoding or running anything.

Real files: the coffee photo, a real PNG stream whose IHDR claims 100000x100000, a real
.npz archive named .npy, real binary and deeply nested YAML.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from vlaskills.failures import FailureCode, InputError
from vlaskills.io import (
    MAX_IMAGE_PIXELS,
    check_box_values,
    check_intrinsics_values,
    check_output_file,
    check_text_file,
)
from vlaskills.sources.files import parse_intrinsics, read_depth, read_image


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_claiming(width: int, height: int) -> bytes:
    """A well-formed PNG stream of a few hundred bytes whose header claims width x height."""
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    rows = zlib.compress(b"\x00" * 1000)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", rows)
        + _chunk(b"IEND", b"")
    )


@pytest.mark.parametrize(("width", "height"), [(100_000, 100_000), (10_000, 6_000)])
def test_a_decompression_bomb_is_refused_from_its_header(tmp_path: Path, width, height):
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(png_claiming(width, height))
    assert width * height > MAX_IMAGE_PIXELS
    with pytest.raises(InputError, match="at most 50 MP") as info:
        read_image(bomb)
    assert info.value.code is FailureCode.INVALID_INPUT
    with pytest.raises(InputError, match="at most 50 MP"):
        read_depth(bomb)


def test_an_image_under_the_cap_still_reads(samples: Path):
    assert read_image(samples / "coffee.png").shape == (400, 600, 3)


@pytest.mark.parametrize("kind", ["npz", "zip", "text"])
def test_a_file_named_npy_that_is_no_npy_array_is_invalid_input(tmp_path: Path, kind: str):
    path = tmp_path / "depth.npy"
    if kind == "npz":  # np.savez appends .npz: write it elsewhere, then name it .npy
        np.savez(tmp_path / "depth.npz", depth=np.ones((4, 4), np.float32))
        (tmp_path / "depth.npz").rename(path)
    elif kind == "zip":
        import zipfile

        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("x.txt", "not an array")
    else:
        path.write_text("1.0 2.0\n3.0 4.0\n")
    with pytest.raises(InputError, match=r"not a \.npy array"):
        read_depth(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1e308,1e308,320,240", "fx = 1e\\+308 px is outside"),
        ("1e-300,1e-300,320,240", "fx = 1e-300 px is outside"),
        ("500,500,1e300,240", "cx = 1e\\+300 px is beyond"),
        ("inf,500,320,240", "fx must be a finite number"),
        ("500,nan,320,240", "fy must be a finite number"),
    ],
)
def test_intrinsics_out_of_range_are_invalid_input(text: str, message: str):
    with pytest.raises(InputError, match=message):
        parse_intrinsics(text, 640, 480)


def test_intrinsics_values_from_json_numbers():
    assert check_intrinsics_values([500, 500.5, 320, 240]) == [500.0, 500.5, 320.0, 240.0]
    with pytest.raises(InputError, match="fx must be a finite number") as info:
        check_intrinsics_values([10**400, 500, 320, 240])  # float() of it overflows
    assert len(info.value.message) < 300  # the 401-digit number is not echoed in full
    with pytest.raises(InputError, match="4 numbers"):
        check_intrinsics_values([500, 500, 320])


def test_box_values_must_be_finite_pixels():
    assert check_box_values([0, 0, 10.5, 10]) == [0.0, 0.0, 10.5, 10.0]
    for box in ([0, 0, 1e300, 1e300], [0, 0, float("inf"), 1], [0, 0, 10**400, 1], [True, 0, 1, 1]):
        with pytest.raises(InputError, match="finite pixel coordinates"):
            check_box_values(box)


@pytest.mark.parametrize("kind", ["binary", "flow", "block"])
def test_binary_or_deeply_nested_yaml_is_invalid_input(tmp_path: Path, kind: str):
    path = tmp_path / "spec.yaml"
    if kind == "binary":
        path.write_bytes(bytes(range(256)) * 8)
        message = "not UTF-8 text"
    elif kind == "flow":  # [[[[...]]]]: a RecursionError in YAML's composer before
        path.write_text("[" * 5000 + "]" * 5000)
        message = "nests deeper than"
    else:  # the same nesting as indented block mappings
        path.write_text("".join(f"{'  ' * i}k{i}:\n" for i in range(200)) + "  " * 200 + "v\n")
        message = "nests deeper than"
    with pytest.raises(InputError, match=message):
        check_text_file(path, "tree spec")


def test_real_configs_and_specs_pass_the_text_check():
    root = Path(__file__).resolve().parents[1] / "config"
    for path in [*root.glob("*.yaml"), *(root / "trees").glob("*.yaml")]:
        check_text_file(path, "config")


def test_output_files_are_checked_before_any_work(tmp_path: Path):
    assert check_output_file(tmp_path / "out.png", "--annotate") == tmp_path / "out.png"
    (tmp_path / "folder.png").mkdir()
    cases = {
        tmp_path: "no known image extension",
        tmp_path / "out.xyz": "no known image extension",
        tmp_path / "folder.png": "is a directory",
        tmp_path / "missing" / "out.png": "does not exist",
        Path("/dev/full"): "no known image extension",
    }
    link = tmp_path / "device.png"
    link.symlink_to("/dev/full")  # an unwritable device under an image name
    cases[link] = "a device"
    for path, message in cases.items():
        with pytest.raises(InputError, match=message):
            check_output_file(path, "--annotate")


def test_a_long_path_is_quoted_cut_not_whole(tmp_path: Path):
    """A 5,000-character --config path (the CLI fuzz suite's case) is quoted at most 200
    characters, whichever check refuses it."""
    long_name = str(tmp_path / ("x" * 5000))
    with pytest.raises(InputError) as info:
        check_text_file(long_name, "config")
    assert long_name[:1000] not in info.value.message and len(info.value.message) < 400
    with pytest.raises(InputError) as info:
        read_image(long_name + ".png")
    assert long_name[:1000] not in info.value.message
