"""The pixel size a PNG or JPEG stream claims, read from its header alone.

The frame readers refuse an image that claims more pixels than they decode
(:data:`vlaskills.io.MAX_IMAGE_PIXELS`) before decoding it. PNG and JPEG, what
cameras and users pass, are read here without Pillow, whose import costs a
one-shot command ~20 ms; other formats go to Pillow's header reader.

- PNG: the signature, then the IHDR chunk: width and height as big-endian 32-bit.
- JPEG: markers from SOI on; each segment's 2-byte length skips it, until a
  start-of-frame (SOF0-SOF15 but DHT, JPG and DAC), whose payload has the
  precision byte, then height and width as big-endian 16-bit.
"""

from __future__ import annotations

import struct

__all__ = ["claimed_size"]

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOI = b"\xff\xd8"
# start-of-frame markers: 0xC0-0xCF except DHT (C4), JPG (C8) and DAC (CC)
_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
# markers without a length: TEM, RST0-7, SOI, EOI
_STANDALONE = frozenset({0x01, *range(0xD0, 0xD9)})


def claimed_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG or JPEG header; None for other or unreadable streams
    (the caller asks another reader, then the decoder decides)."""
    if data.startswith(_PNG_SIGNATURE):
        return _png_size(data)
    if data.startswith(_JPEG_SOI):
        return _jpeg_size(data)
    return None


def _png_size(data: bytes) -> tuple[int, int] | None:
    # signature (8), chunk length (4), "IHDR" (4), width (4), height (4)
    if len(data) < 24 or data[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    at = 2
    while at + 4 <= len(data):
        if data[at] != 0xFF:
            return None  # not at a marker: a corrupt stream, left to the decoder
        marker = data[at + 1]
        if marker == 0xFF:  # fill byte before a marker
            at += 1
            continue
        if marker in _STANDALONE:
            at += 2
            continue
        (length,) = struct.unpack(">H", data[at + 2 : at + 4])
        if length < 2:
            return None
        if marker in _SOF:
            if at + 9 > len(data):
                return None
            height, width = struct.unpack(">HH", data[at + 5 : at + 9])
            return int(width), int(height)
        if marker == 0xDA:  # start of scan before any frame header
            return None
        at += 2 + length
    return None
