"""Frames from files: what they hold, and that each says which file and when."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from vlaskills.failures import FailureCode, InputError
from vlaskills.sources import frame_ref
from vlaskills.sources.files import load_frame

MTIME_NS = 1_700_000_000_123_456_789


def test_a_file_frame_says_which_file_and_when_it_was_written(samples: Path, tmp_path: Path):
    image = tmp_path / "motorcycle.png"
    shutil.copy(samples / "motorcycle.png", image)
    os.utime(image, ns=(MTIME_NS, MTIME_NS))
    k = (samples / "intrinsics.txt").read_text()
    frame = load_frame(image, samples / "motorcycle_depth.png", k)
    assert frame.source == f"file:{image}" and frame.stamp_ns == MTIME_NS
    assert frame.depth is not None and frame.intrinsics is not None
    assert frame.frame_id == "camera_color_optical_frame"
    relative = Path(os.path.relpath(image))
    assert load_frame(relative).source == f"file:{relative}"  # the path as passed
    assert load_frame(image, source="file:as-sent.png").source == "file:as-sent.png"


def test_frame_ref_is_the_frames_identity_as_json(samples: Path):
    frame = load_frame(samples / "coffee.png")
    assert frame_ref(frame) == {
        "id": f"file:{samples / 'coffee.png'}",
        "stamp": round(frame.stamp, 6),
        "stamp_ns": frame.stamp_ns,
        "source": "file",
        "frame_id": "camera_color_optical_frame",
        "size": [600, 400],
        "depth": False,
    }


def test_depth_must_fit_the_image_and_come_with_intrinsics(samples: Path):
    with pytest.raises(InputError, match="depth is 640x480 but the image is 600x400"):
        load_frame(samples / "coffee.png", samples / "motorcycle_depth.png")
    with pytest.raises(InputError, match="without camera intrinsics") as err:
        load_frame(samples / "motorcycle.png", samples / "motorcycle_depth.npy")
    assert err.value.code is FailureCode.NO_CAMERA_INFO
    npy = load_frame(
        samples / "motorcycle.png",
        samples / "motorcycle_depth.npy",
        (samples / "intrinsics.txt").read_text(),
    )
    assert npy.depth is not None and np.isfinite(npy.depth).any()
