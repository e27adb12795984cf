"""Frame sources: files named in a call, a directory replayed as a camera, a ROS 2 bag."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from vlaskills.failures import FailureCode, InputError
from vlaskills.mcp.sources import DirectoryCamera, FrameSource, frame_from_arguments, open_camera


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
    assert first.id == "camera:0 (coffee.png)" and first.frame.depth is None
    assert second.id == "camera:1 (motorcycle.png)" and second.frame.depth is not None
    depth_mm = cv2.imread(str(rgbd_dir / "motorcycle_depth.png"), cv2.IMREAD_ANYDEPTH)
    np.testing.assert_allclose(second.frame.depth, depth_mm * 0.001, rtol=1e-6)
    k = second.frame.intrinsics
    fx = float((rgbd_dir / "intrinsics.txt").read_text().split(",")[0])
    assert k is not None and (k.width, k.height) == (640, 480) and k.fx == pytest.approx(fx)
    assert third.id == first.id  # it loops
    assert first.frame.stamp <= second.frame.stamp <= third.frame.stamp
    ref = second.ref()
    assert ref["source"] == "camera" and ref["depth"] is True and ref["size"] == [640, 480]
    assert camera.describe()["with_depth"] == 1


def test_directory_camera_on_the_clock_serves_the_frame_due_now(rgbd_dir: Path):
    camera = DirectoryCamera(rgbd_dir, fps=0.001)  # one frame per 1000 s: frame 0 for now
    assert camera.latest().id == camera.latest().id == "camera:0 (coffee.png)"


@pytest.mark.parametrize(
    ("setup", "message"),
    [("missing", "does not exist"), ("empty", "has no images")],
)
def test_directory_camera_errors_name_the_problem(tmp_path: Path, setup: str, message: str):
    path = tmp_path / "cam"
    if setup == "empty":
        path.mkdir()
    with pytest.raises(InputError, match=message):
        DirectoryCamera(path)


def test_frames_from_call_arguments(samples: Path, rgbd_dir: Path):
    cameras = {"camera": DirectoryCamera(rgbd_dir)}
    by_file = frame_from_arguments(
        {"image": str(samples / "coffee.png")}, cameras, allow_any_path=True
    )
    assert by_file.id == f"file:{samples / 'coffee.png'}" and by_file.source == "file"
    assert by_file.frame.stamp == pytest.approx((samples / "coffee.png").stat().st_mtime)
    relative = frame_from_arguments({"image": "coffee.png"}, {}, image_root=samples)
    assert relative.id == "file:coffee.png"  # the path as sent, never the resolved one
    assert (relative.frame.rgb == by_file.frame.rgb).all()
    assert frame_from_arguments({}, cameras).source == "camera"  # the only camera is the default
    rgbd = frame_from_arguments(
        {
            "image": str(samples / "motorcycle.png"),
            "depth": str(samples / "motorcycle_depth.npy"),
            "intrinsics": [float(v) for v in (samples / "intrinsics.txt").read_text().split(",")],
        },
        {},
        image_root=samples,
    )
    assert rgbd.frame.depth is not None and rgbd.frame.intrinsics is not None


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


def _write_bag(path: Path, rgb: np.ndarray, depth_mm: np.ndarray, k: list[float] | None) -> None:
    rosbags = pytest.importorskip("rosbags")
    del rosbags
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    t = store.types
    h, w = depth_mm.shape

    def header(ns: int, frame: str):
        stamp = t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def image(ns: int, encoding: str, data: np.ndarray, step: int):
        return t["sensor_msgs/msg/Image"](
            header=header(ns, "cam_optical"),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=step,
            data=np.ascontiguousarray(data).view(np.uint8).reshape(-1),
        )

    roi = t["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    info = t["sensor_msgs/msg/CameraInfo"](
        header=header(0, "cam_optical"),
        height=h,
        width=w,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([k[0], 0, k[2], 0, k[1], k[3], 0, 0, 1] if k else [0.0] * 9),
        r=np.eye(3).reshape(-1),
        p=np.zeros(12),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        colour = writer.add_connection("/cam/color", "sensor_msgs/msg/Image", typestore=store)
        depth = writer.add_connection("/cam/depth", "sensor_msgs/msg/Image", typestore=store)
        infos = writer.add_connection("/cam/info", "sensor_msgs/msg/CameraInfo", typestore=store)
        if k is not None:
            writer.write(infos, 1, store.serialize_cdr(info, "sensor_msgs/msg/CameraInfo"))
        for i in range(2):
            ns = 10**9 + i * 10**8
            bgr = np.ascontiguousarray(rgb[..., ::-1])
            msg = image(ns, "bgr8", bgr, w * 3)
            writer.write(colour, ns, store.serialize_cdr(msg, "sensor_msgs/msg/Image"))
            dmsg = image(ns + 10**6, "16UC1", depth_mm.astype(np.uint16), w * 2)
            writer.write(depth, ns + 10**6, store.serialize_cdr(dmsg, "sensor_msgs/msg/Image"))


def test_a_ros2_bag_replays_as_an_rgbd_camera(motorcycle, tmp_path: Path):
    k = motorcycle.intrinsics
    depth_mm = np.round(motorcycle.depth * 1000).astype(np.uint16)
    bag = tmp_path / "bag"
    _write_bag(bag, motorcycle.rgb, depth_mm, [k.fx, k.fy, k.cx, k.cy])
    with open_camera(bag) as camera:  # type: ignore[attr-defined]
        assert isinstance(camera, FrameSource)
        first, second = camera.latest(), camera.latest()
        described = camera.describe()
    np.testing.assert_array_equal(first.frame.rgb, motorcycle.rgb)
    assert first.frame.depth is not None
    np.testing.assert_allclose(first.frame.depth, depth_mm * 0.001, rtol=1e-6)
    assert first.frame.intrinsics is not None and first.frame.intrinsics.fx == pytest.approx(k.fx)
    assert first.frame.frame_id == "cam_optical" and first.frame.stamp == pytest.approx(1.0)
    assert second.frame.stamp == pytest.approx(1.1) and second.id == "camera:1 (/cam/color)"
    assert described["depth_topic"] == "/cam/depth" and described["frames"] == 2


def test_a_bag_with_depth_but_no_camera_info_says_which(motorcycle, tmp_path: Path):
    bag = tmp_path / "bag"
    _write_bag(bag, motorcycle.rgb, np.round(motorcycle.depth * 1000).astype(np.uint16), None)
    with open_camera(bag) as camera:  # type: ignore[attr-defined]
        with pytest.raises(InputError, match="no sensor_msgs/msg/CameraInfo") as err:
            camera.latest()
    assert err.value.code is FailureCode.NO_CAMERA_INFO


def test_a_bag_without_a_colour_topic_says_so(motorcycle, tmp_path: Path):
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection("/cam/info", "sensor_msgs/msg/CameraInfo", typestore=store)
    with pytest.raises(InputError, match="no colour"):
        open_camera(bag)
