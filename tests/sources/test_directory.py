"""A directory of images replayed as a camera: stepping, the clock, depth, identity."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from vlaskills.failures import InputError
from vlaskills.sources import DirectoryCamera, FrameSource, frame_ref


@pytest.fixture
def rgbd_dir(samples: Path, tmp_path: Path) -> Path:
    """coffee.png (colour only), then motorcycle.png with its depth, and intrinsics.txt."""
    for name in ("coffee.png", "motorcycle.png", "motorcycle_depth.png", "intrinsics.txt"):
        shutil.copy(samples / name, tmp_path / name)
    return tmp_path


def test_directory_camera_steps_through_its_frames_with_depth_and_intrinsics(rgbd_dir: Path):
    camera = DirectoryCamera(rgbd_dir)
    assert isinstance(camera, FrameSource)
    first, second, third = camera.latest(), camera.latest(), camera.latest()
    assert first.source == "camera:0 (coffee.png)" and first.depth is None
    assert second.source == "camera:1 (motorcycle.png)" and second.depth is not None
    depth_mm = cv2.imread(str(rgbd_dir / "motorcycle_depth.png"), cv2.IMREAD_ANYDEPTH)
    np.testing.assert_allclose(second.depth, depth_mm * 0.001, rtol=1e-6)
    k = second.intrinsics
    fx = float((rgbd_dir / "intrinsics.txt").read_text().split(",")[0])
    assert k is not None and (k.width, k.height) == (640, 480) and k.fx == pytest.approx(fx)
    assert third.source == first.source  # it loops
    assert 0 < first.stamp_ns <= second.stamp_ns <= third.stamp_ns  # when each was served
    ref = frame_ref(second)
    assert ref["source"] == "camera" and ref["depth"] is True and ref["size"] == [640, 480]
    assert ref["id"] == second.source and ref["stamp_ns"] == second.stamp_ns
    assert camera.describe()["with_depth"] == 1


def test_directory_camera_on_the_clock_serves_the_frame_due_now(rgbd_dir: Path):
    camera = DirectoryCamera(rgbd_dir, "front", fps=0.001)  # one frame per 1000 s: frame 0
    a, b = camera.latest(), camera.latest()
    assert a.source == b.source == "front:0 (coffee.png)"
    assert a.stamp_ns == b.stamp_ns  # the time frame 0 was due: replay start


@pytest.mark.parametrize(
    ("setup", "name", "message"),
    [
        ("missing", "camera", "does not exist"),
        ("empty", "camera", "has no images"),
        ("empty", "a:b", "a name without ':'"),
    ],
)
def test_directory_camera_errors_name_the_problem(tmp_path: Path, setup, name, message):
    path = tmp_path / "cam"
    if setup == "empty":
        path.mkdir()
    with pytest.raises(InputError, match=message):
        DirectoryCamera(path, name)
