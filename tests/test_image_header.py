"""PNG and JPEG sizes from their headers alone, as Pillow reads them; bombs refused."""

from __future__ import annotations

import io
import struct
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from vlaskills.failures import InputError
from vlaskills.sources.files import read_image
from vlaskills.sources.image_header import claimed_size


@pytest.mark.parametrize("suffix", [".png", ".jpg"])
@pytest.mark.parametrize(("width", "height"), [(640, 480), (741, 500), (1, 1), (37, 2001)])
def test_the_size_is_the_one_pillow_reads(suffix: str, width: int, height: int):
    image = np.random.default_rng(width).integers(0, 255, (height, width, 3), dtype=np.uint8)
    data = cv2.imencode(suffix, image)[1].tobytes()
    assert claimed_size(data) == Image.open(io.BytesIO(data)).size == (width, height)


@pytest.mark.parametrize(
    "options", [{"progressive": True}, {"exif": Image.Exif()}, {"quality": 5, "optimize": True}]
)
def test_jpeg_variants_with_segments_before_the_frame(options: dict):
    image = Image.fromarray(np.full((123, 321, 3), 90, dtype=np.uint8))
    data = io.BytesIO()
    image.save(data, "JPEG", **options)
    assert claimed_size(data.getvalue()) == (321, 123)


def _jpeg_claiming(width: int, height: int) -> bytes:
    app0 = b"\xff\xe0" + struct.pack(">H", 16) + b"JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00"
    sof0 = b"\xff\xc0" + struct.pack(">HBHHB", 11, 8, height, width, 1) + b"\x01\x11\x00"
    return b"\xff\xd8" + app0 + b"\xff" + sof0 + b"\xff\xd9"  # a fill byte before SOF0


def test_a_jpeg_claiming_too_many_pixels_is_refused_before_decoding(tmp_path: Path):
    assert claimed_size(_jpeg_claiming(60_000, 50_000)) == (60_000, 50_000)
    bomb = tmp_path / "bomb.jpg"
    bomb.write_bytes(_jpeg_claiming(60_000, 50_000))
    with pytest.raises(InputError, match="claims 60000x50000 pixels; at most 50 MP"):
        read_image(bomb)


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"\x89PNG\r\n\x1a\n",
        b"\xff\xd8\xff",
        b"\xff\xd8\x00\x00\x00\x00",
        b"GIF89a" + bytes(20),
    ],
    ids=["empty", "png-signature-only", "jpeg-cut", "jpeg-no-marker", "gif"],
)
def test_unreadable_or_other_streams_are_left_to_the_other_readers(data: bytes):
    assert claimed_size(data) is None


def test_reading_a_png_does_not_import_pillow(samples: Path):
    code = (
        "import sys\nfrom vlaskills.sources.files import read_image\n"
        f"read_image({str(samples / 'coffee.png')!r})\nprint('PIL' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
