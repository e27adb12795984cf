"""A tool call's frame: files named in the call (confined), or a camera (--camera PATH)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.sources.bagutil import write_bag
from vlaskills.failures import InputError
from vlaskills.mcp.sources import DirectoryCamera, FrameSource, frame_from_arguments, open_camera
from vlaskills.sources import BagCamera, frame_ref


@pytest.fixture
def rgbd_dir(samples: Path, tmp_path: Path) -> Path:
    """coffee.png (colour only), then motorcycle.png with its depth, and intrinsics.txt."""
    for name in ("coffee.png", "motorcycle.png", "motorcycle_depth.png", "intrinsics.txt"):
        shutil.copy(samples / name, tmp_path / name)
    return tmp_path


def test_frames_from_call_arguments(samples: Path, rgbd_dir: Path):
    cameras = {"camera": DirectoryCamera(rgbd_dir)}
    by_file = frame_from_arguments(
        {"image": str(samples / "coffee.png")}, cameras, allow_any_path=True
    )
    assert by_file.source == f"file:{samples / 'coffee.png'}"
    assert by_file.stamp_ns == (samples / "coffee.png").stat().st_mtime_ns
    ref = frame_ref(by_file)
    assert ref["id"] == by_file.source and ref["source"] == "file"
    assert ref["stamp_ns"] == by_file.stamp_ns and ref["stamp"] == pytest.approx(by_file.stamp)
    relative = frame_from_arguments({"image": "coffee.png"}, {}, image_root=samples)
    assert relative.source == "file:coffee.png"  # the path as sent, never the resolved one
    assert (relative.rgb == by_file.rgb).all()
    only = frame_from_arguments({}, cameras)  # the only camera is the default
    assert frame_ref(only)["source"] == "camera" and only.source == "camera:0 (coffee.png)"
    rgbd = frame_from_arguments(
        {
            "image": str(samples / "motorcycle.png"),
            "depth": str(samples / "motorcycle_depth.npy"),
            "intrinsics": [float(v) for v in (samples / "intrinsics.txt").read_text().split(",")],
        },
        {},
        image_root=samples,
    )
    assert rgbd.depth is not None and rgbd.intrinsics is not None
    assert frame_ref(rgbd)["depth"] is True and frame_ref(rgbd)["size"] == [640, 480]


def test_a_long_path_is_named_cut_in_the_frame_source(samples: Path, tmp_path: Path):
    folder = tmp_path / ("d" * 250)
    folder.mkdir()
    shutil.copy(samples / "coffee.png", folder / "coffee.png")
    sent = f"{folder.name}/coffee.png"
    frame = frame_from_arguments({"image": sent}, {}, image_root=tmp_path)
    assert frame.source == f"file:{sent[:200]}…"


@pytest.mark.parametrize(
    ("arguments", "root", "message"),
    [
        ({}, None, "no frame: pass image"),
        ({"camera": "camera", "image": "a.png"}, None, "either image or camera"),
        ({"camera": "rear"}, None, "unknown camera 'rear'"),
        ({"image": "/etc/hostname"}, "samples", "outside the server's image root"),
        ({"image": "nope.png"}, "samples", "is absent or not a readable file"),
        ({"image": "coffee.png", "depth": "motorcycle_depth.png"}, "samples", "depth is 640x480"),
        ({"image": "motorcycle.png", "depth": "motorcycle_depth.npy"}, "samples", "intrinsics"),
    ],
)
def test_bad_frame_arguments_are_input_errors(samples: Path, arguments, root, message):
    cameras = {} if "camera" not in arguments else {"camera": DirectoryCamera(samples)}
    with pytest.raises(InputError, match=message):
        frame_from_arguments(arguments, cameras, image_root=samples if root else None)


def test_open_camera_opens_a_directory_or_a_bag(motorcycle, rgbd_dir: Path, tmp_path: Path):
    camera = open_camera(rgbd_dir, "front")
    assert isinstance(camera, DirectoryCamera) and isinstance(camera, FrameSource)
    assert frame_ref(camera.latest())["source"] == "front"
    bag = tmp_path / "bag"
    write_bag(bag, motorcycle, [(10**9, 10**9 + 10**6)])
    with open_camera(bag, "arm") as recorded:  # type: ignore[attr-defined]
        assert isinstance(recorded, BagCamera) and isinstance(recorded, FrameSource)
        frame = recorded.latest()
    np.testing.assert_array_equal(frame.rgb, motorcycle.rgb)
    ref = frame_ref(frame)
    assert ref["source"] == "arm" and ref["id"] == "arm:0 (/cam/color)"
    assert ref["stamp_ns"] == 10**9 and ref["frame_id"] == "cam_optical" and ref["depth"]
