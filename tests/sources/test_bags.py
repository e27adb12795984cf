"""The one bag reader: colour, depth and CameraInfo paired by the documented policy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.sources.bagutil import COLOUR, DEPTH, write_bag
from vlaskills.failures import FailureCode, InputError
from vlaskills.sources import BagCamera, BagReader, FrameSource, frame_ref

pytest.importorskip("rosbags", reason="rosbags is part of the ros extra")

S = 10**9  # ns per second
MS = 10**6
T0 = 1_700_000_000 * S + 123_456_789  # a float second count holds this only to ~0.2 us


def stamps(reader: BagReader) -> list[int]:
    return [f.stamp_ns for f in reader.frames()]


def test_a_bag_frame_carries_its_exact_stamp_and_source(motorcycle, tmp_path: Path):
    write_bag(tmp_path / "bag", motorcycle, [(T0, T0), (T0 + 100 * MS, T0 + 101 * MS)])
    with BagReader(tmp_path / "bag", name="arm") as reader:
        first, second = list(reader.frames())
    assert first.stamp_ns == T0 and type(first.stamp_ns) is int
    assert second.stamp_ns == T0 + 100 * MS
    assert (first.source, second.source) == (f"arm:0 ({COLOUR})", f"arm:1 ({COLOUR})")
    np.testing.assert_array_equal(first.rgb, motorcycle.rgb)
    assert first.depth is not None and first.intrinsics is not None
    depth_mm = np.round(motorcycle.depth * 1000).astype(np.uint16)
    np.testing.assert_allclose(first.depth, depth_mm * 0.001, rtol=1e-6)
    assert first.intrinsics.fx == pytest.approx(motorcycle.intrinsics.fx)
    assert first.frame_id == "cam_optical"  # CameraInfo's header frame, not the image's


@pytest.mark.parametrize(
    ("skew_ms", "max_skew", "frames"),
    [(1, 0.02, 1), (19, 0.02, 1), (21, 0.02, 0), (21, 0.05, 1), (-15, 0.02, 1), (-30, 0.02, 0)],
)
def test_colour_pairs_with_depth_within_max_skew(motorcycle, tmp_path, skew_ms, max_skew, frames):
    """Depth stamped ``skew_ms`` after (or before) the colour image pairs iff within max_skew;
    a colour image without depth in reach is no frame (frames are RGB-D)."""
    write_bag(tmp_path / "bag", motorcycle, [(S, S + skew_ms * MS)])
    with BagReader(tmp_path / "bag", max_skew=max_skew) as reader:
        assert len(list(reader.frames())) == frames
        assert len(reader.sets()) == frames


def test_the_nearest_depth_pairs_and_only_once(motorcycle, tmp_path: Path):
    images = [(None, S - 10 * MS), (S, None), (None, S + 4 * MS), (S + 9 * MS, None)]
    write_bag(tmp_path / "bag", motorcycle, images)
    with BagReader(tmp_path / "bag") as reader:
        (only,) = reader.sets()
    # colour at 1.000 s takes the depth 4 ms after (not the one 10 ms before); the colour
    # at 1.009 s finds no unused depth within 20 ms
    assert (only.stamp_ns, only.depth) == (S, S + 4 * MS)


def test_a_skewed_frame_is_skipped_and_later_ones_still_pair(motorcycle, tmp_path: Path):
    images = [(S, S + MS), (S + 100 * MS, S + 130 * MS), (S + 200 * MS, S + 200 * MS)]
    write_bag(tmp_path / "bag", motorcycle, images)
    with BagReader(tmp_path / "bag") as reader:
        assert stamps(reader) == [S, S + 200 * MS]
        assert [f.source for f in reader.frames()] == [f"bag:0 ({COLOUR})", f"bag:1 ({COLOUR})"]
    with BagReader(tmp_path / "bag", max_skew=0.05) as reader:
        assert stamps(reader) == [S, S + 100 * MS, S + 200 * MS]
    with BagReader(tmp_path / "bag", depth_topic="") as reader:  # colour only: every image
        frames = list(reader.frames())
        assert [f.depth for f in frames] == [None] * 3 and len(reader.sets()) == 3


def test_the_last_frame_does_not_wait_for_a_depth_that_never_comes(motorcycle, tmp_path: Path):
    write_bag(tmp_path / "bag", motorcycle, [(S, S - 5 * MS)])  # depth before colour, then end
    with BagReader(tmp_path / "bag") as reader:
        assert stamps(reader) == [S]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_stepping_gives_the_frames_streaming_gives(motorcycle, tmp_path: Path, storage: str):
    images = [(S + i * 100 * MS, S + i * 100 * MS + (40 * MS if i == 1 else MS)) for i in range(4)]
    write_bag(tmp_path / "bag", motorcycle, images, storage=storage)
    with BagReader(tmp_path / "bag") as reader:
        streamed = list(reader.frames())
        stepped = [reader.frame(i) for i in range(len(reader.sets()))]
    assert len(streamed) == 3
    for a, b in zip(streamed, stepped, strict=True):
        assert (a.stamp_ns, a.source, a.frame_id) == (b.stamp_ns, b.source, b.frame_id)
        assert a.intrinsics == b.intrinsics and (a.rgb == b.rgb).all()
        assert a.depth is not None and b.depth is not None and (a.depth == b.depth).all()


def test_camera_info_is_the_latest_before_else_the_bags_first(motorcycle, tmp_path: Path):
    size = (motorcycle.width, motorcycle.height)
    infos = [(S + 150 * MS, size)]  # the driver's first CameraInfo comes after frame 0
    write_bag(tmp_path / "bag", motorcycle, [(S, S), (S + 200 * MS, S + 200 * MS)], infos=infos)
    with BagReader(tmp_path / "bag") as reader:
        sets = reader.sets()
        frames = list(reader.frames())
    assert [s.info for s in sets] == [S + 150 * MS, S + 150 * MS]
    assert all(f.intrinsics is not None and f.frame_id == "cam_optical" for f in frames)


def test_camera_info_of_another_size_is_not_used(motorcycle, tmp_path: Path):
    write_bag(tmp_path / "bag", motorcycle, [(S, S)], infos=[(1, (320, 240))])
    with BagReader(tmp_path / "bag") as reader:
        (frame,) = reader.frames()
        assert frame.intrinsics is None and frame.frame_id == "cam_colour_frame"
        assert "CameraInfo is for 320x240" in reader.problems[-1]
    with BagCamera(tmp_path / "bag") as camera:
        with pytest.raises(InputError, match="no sensor_msgs/msg/CameraInfo that fits") as err:
            camera.latest()
    assert err.value.code is FailureCode.NO_CAMERA_INFO and "320x240" in err.value.message
    with BagCamera(tmp_path / "bag", intrinsics="500,500,320,240") as camera:  # named instead
        assert camera.latest().intrinsics is not None


def test_a_bag_camera_steps_through_its_frames_and_loops(motorcycle, tmp_path: Path):
    write_bag(tmp_path / "bag", motorcycle, [(S, S + MS), (S + 100 * MS, S + 101 * MS)])
    with BagCamera(tmp_path / "bag") as camera:
        assert isinstance(camera, FrameSource)
        first, second, third = camera.latest(), camera.latest(), camera.latest()
        described = camera.describe()
    assert first.stamp == pytest.approx(1.0) and second.stamp_ns == S + 100 * MS
    assert second.source == f"camera:1 ({COLOUR})" and third.source == first.source
    ref = frame_ref(second)
    assert ref["id"] == second.source and ref["source"] == "camera"
    assert ref["stamp_ns"] == S + 100 * MS and ref["stamp"] == pytest.approx(1.1)
    assert described["depth_topic"] == DEPTH and described["frames"] == 2
    assert described["max_skew_s"] == 0.02 and described["intrinsics"] is True


def test_a_bag_with_depth_but_no_camera_info_says_which(motorcycle, tmp_path: Path):
    write_bag(tmp_path / "bag", motorcycle, [(S, S)], infos=[])
    with BagCamera(tmp_path / "bag") as camera:
        assert camera.describe()["intrinsics"] is False
        with pytest.raises(InputError, match="no sensor_msgs/msg/CameraInfo") as err:
            camera.latest()
    assert err.value.code is FailureCode.NO_CAMERA_INFO


def test_a_bag_camera_without_a_paired_frame_says_why(motorcycle, tmp_path: Path):
    write_bag(tmp_path / "bag", motorcycle, [(S, S + 500 * MS)])
    with pytest.raises(InputError, match=f"no {COLOUR} image with a {DEPTH} image within 0.02 s"):
        BagCamera(tmp_path / "bag")


def test_unreadable_bags_are_input_errors(tmp_path: Path):
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    with pytest.raises(InputError, match="does not exist"):
        BagReader(tmp_path / "missing")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk.mcap").write_bytes(b"not a bag")
    with pytest.raises(InputError, match="cannot read bag"):
        BagReader(tmp_path / "junk" / "junk.mcap")
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / "info_only", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection("/cam/info", "sensor_msgs/msg/CameraInfo", typestore=store)
    with pytest.raises(InputError, match="no colour"):
        BagReader(tmp_path / "info_only")
    with pytest.raises(InputError, match="no colour"):
        BagCamera(tmp_path / "info_only")
