"""Bags through rosbags: `vlaskills replay` equals the offline result frame by frame; recording."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pytest

from vlaskills.failures import InputError
from vlaskills.jsonio import envelope
from vlaskills.samples import sample_frame
from vlaskills.skills.registry import run_skill
from vlaskills.types import Frame

pytest.importorskip("rosbags", reason="rosbags is part of the ros extra")

T0 = 1_700_000_000_000_000_000  # ns
FRAME_ID = "camera_color_optical_frame"


def write_bag(path: Path, storage: str, frames: int = 2, with_images: bool = True) -> list[Frame]:
    """The Middlebury frame as a camera would record it: rgb8, 16UC1 mm, CameraInfo."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from vlaskills.sources.bags import typestore

    store = typestore()
    frame = sample_frame()[0]
    assert frame.depth is not None and frame.intrinsics is not None
    Image = store.types["sensor_msgs/msg/Image"]
    CameraInfo = store.types["sensor_msgs/msg/CameraInfo"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    RegionOfInterest = store.types["sensor_msgs/msg/RegionOfInterest"]
    mm = np.round(frame.depth * 1000).astype(np.uint16)
    k = frame.intrinsics
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    expected = []
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        topics = {
            "/cam/color/image_raw": "sensor_msgs/msg/Image",
            "/cam/aligned_depth_to_color/image_raw": "sensor_msgs/msg/Image",
            "/cam/color/camera_info": "sensor_msgs/msg/CameraInfo",
            "/chatter": "std_msgs/msg/String",
        }
        if not with_images:
            topics = {"/chatter": "std_msgs/msg/String"}
        conns = {t: writer.add_connection(t, kind, typestore=store) for t, kind in topics.items()}
        for i in range(frames):
            stamp = T0 + i * 100_000_000
            head = Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=FRAME_ID)
            if not with_images:
                msg = store.types["std_msgs/msg/String"](data="hi")
                writer.write(conns["/chatter"], stamp, store.serialize_cdr(msg, msg.__msgtype__))
                continue
            messages = {
                "/cam/color/camera_info": CameraInfo(
                    header=head,
                    height=k.height,
                    width=k.width,
                    distortion_model="plumb_bob",
                    d=np.zeros(5),
                    k=np.array([k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1.0]),
                    r=np.eye(3).ravel(),
                    p=np.zeros(12),
                    binning_x=0,
                    binning_y=0,
                    roi=RegionOfInterest(
                        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
                    ),
                ),
                "/cam/aligned_depth_to_color/image_raw": Image(
                    header=head,
                    height=480,
                    width=640,
                    encoding="16UC1",
                    is_bigendian=0,
                    step=1280,
                    data=mm.view(np.uint8).ravel(),
                ),
                "/cam/color/image_raw": Image(
                    header=head,
                    height=480,
                    width=640,
                    encoding="rgb8",
                    is_bigendian=0,
                    step=1920,
                    data=frame.rgb.ravel(),
                ),
            }
            for topic, msg in messages.items():
                writer.write(conns[topic], stamp, store.serialize_cdr(msg, msg.__msgtype__))
            expected.append(
                Frame(
                    rgb=frame.rgb,
                    depth=mm.astype(np.float32) * np.float32(0.001),
                    intrinsics=k,
                    frame_id=FRAME_ID,
                    stamp_ns=stamp,
                    source=f"bag:{i} (/cam/color/image_raw)",
                )
            )
    return expected


def without_timing(payload: dict) -> dict:
    return {k: v for k, v in payload.items() if k != "timing_ms"}


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_replay_equals_the_offline_result_on_every_frame(tmp_path, storage, offline):
    from vlaskills.ros.bags import replay

    bag = tmp_path / "bag"
    frames = write_bag(bag, storage)
    # the object the default (fused) detector finds on the Middlebury frame
    args = {"query": "the motorcycle"}
    results = list(replay(bag, offline, "localize_pose", args))
    assert [r.index for r in results] == [0, 1]
    for replayed, frame in zip(results, frames, strict=True):
        assert (replayed.frame.stamp_ns, replayed.frame.source) == (frame.stamp_ns, frame.source)
        expected = envelope("localize_pose", run_skill("localize_pose", offline, frame, args))
        got = envelope("localize_pose", replayed.outcome)
        assert got["ok"] and got == expected
        assert got["result"]["target"]["label"] == "motorcycle"
        assert got["result"]["pose"]["frame_id"] == FRAME_ID
        assert "pose_in_base" in got["result"]  # the config's base frame


def test_replay_and_an_mcp_bag_camera_read_the_same_frames(tmp_path, offline):
    """One reader, one pairing policy: `vlaskills replay` and `vlaskills serve --camera BAG`
    see the same synchronised frames (a frame whose depth is 40 ms off is neither's)."""
    from tests.sources.bagutil import write_bag as write_rgbd_bag
    from vlaskills.mcp.sources import open_camera
    from vlaskills.ros.bags import replay

    bag = tmp_path / "bag"
    s, ms = 10**9, 10**6
    write_rgbd_bag(bag, sample_frame()[0], [(s, s), (s + 100 * ms, s + 140 * ms), (2 * s, 2 * s)])
    replayed = [r.frame for r in replay(bag, offline, None, {}, max_frames=5)]
    with open_camera(bag, "bag") as camera:  # type: ignore[attr-defined]
        served = [camera.latest() for _ in replayed]
    assert [f.stamp_ns for f in replayed] == [s, 2 * s]
    for a, b in zip(replayed, served, strict=True):
        assert (a.source, a.stamp_ns, a.frame_id) == (b.source, b.stamp_ns, b.frame_id)
        assert (a.rgb == b.rgb).all() and a.depth is not None and b.depth is not None
        assert (a.depth == b.depth).all() and a.intrinsics == b.intrinsics


def replay_args(*argv: str) -> argparse.Namespace:
    from vlaskills.ros.cli import add_parsers

    def common(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--config")
        parser.add_argument("--set", dest="overrides", action="append", default=[])
        parser.add_argument("--json", action="store_true")
        parser.add_argument("-v", "--verbose", action="count", default=0)

    parser = argparse.ArgumentParser()
    add_parsers(parser.add_subparsers(dest="command"), common)
    return parser.parse_args(argv)


def test_replay_command_json(tmp_path, capsys, model_store):
    from vlaskills.ros.cli import HANDLERS

    bag = tmp_path / "bag"
    write_bag(bag, "mcap")
    threshold = "detection.score_threshold=0.15"
    args = replay_args(
        "replay", str(bag), "--json", "--set", threshold, "--set", "segmenter.backend=box"
    )
    assert HANDLERS["replay"](args) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["ok"] and payload["skill"] == "detect" and payload["summary"]["frames"] == 2
    for frame in payload["frames"]:
        labels = {d["label"] for d in frame["detections"]}
        assert "motorcycle" in labels  # the fused detector's harmonised, lower-case labels
        assert all(label == label.lower() for label in labels), labels

    args = replay_args("replay", str(bag), "--query", "laptop", "--json", "--set", threshold)
    assert HANDLERS["replay"](args) == 1
    payload = json.loads(capsys.readouterr().out)
    assert payload["summary"]["failed"] == {"NOT_FOUND": 2}
    assert payload["frames"][1]["failure"]["evidence"]["candidates"]


def test_replay_refuses_what_it_cannot_read(tmp_path, offline):
    from vlaskills.ros.bags import replay

    with pytest.raises(InputError, match="does not exist"):
        list(replay(tmp_path / "missing", offline, None, {}))
    (tmp_path / "junk.mcap").write_bytes(b"not a bag")
    with pytest.raises(InputError, match="cannot read bag"):
        list(replay(tmp_path / "junk.mcap", offline, None, {}))
    write_bag(tmp_path / "chatter", "mcap", with_images=False)
    with pytest.raises(InputError, match="no colour sensor_msgs/msg/Image topic"):
        list(replay(tmp_path / "chatter", offline, None, {}))


def test_recorder_writes_what_the_node_publishes(tmp_path, rclpy_ready):
    from rosbags.highlevel import AnyReader

    from vlaskills.ros.bags import BagRecorder, typestore
    from vlaskills.ros.messages import detection_array, header
    from vlaskills.sources.conversions import image_from_array, rgb_from_image
    from vlaskills.types import Detections

    frame = sample_frame()[0]
    head = header(T0, FRAME_ID)
    recorder = BagRecorder(tmp_path / "rec", "mcap", max_queue=16)
    recorder.write("/camera/color/image_raw", image_from_array(frame.rgb, "rgb8", head))
    seen = Detections(np.array([[1, 2, 3, 4]]), [0.5], ("Mug",))
    recorder.write("/vision/detections", detection_array(head, seen))
    recorder.close()
    assert (recorder.written, recorder.dropped) == (2, 0)
    with pytest.raises(InputError, match="exists"):
        BagRecorder(tmp_path / "rec")
    with AnyReader([tmp_path / "rec"], default_typestore=typestore()) as reader:
        got = {c.topic: reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()}
    assert np.array_equal(rgb_from_image(got["/camera/color/image_raw"]), frame.rgb)
    assert got["/vision/detections"].detections[0].results[0].hypothesis.class_id == "Mug"


def test_the_node_records_its_inputs_and_outputs_for_replay(tmp_path, ros_client, offline):
    from vision_msgs.msg import Detection2DArray

    from tests.ros.rosutil import start_node, wait_until
    from vlaskills.ros.bags import replay
    from vlaskills.ros.sample_camera import SampleCamera

    bag = tmp_path / "recorded"
    node = "vlaskills_recording_node"
    proc = start_node(
        node,
        "color_topic:=/rec/color/image_raw",
        "depth_topic:=/rec/aligned_depth_to_color/image_raw",
        "camera_info_topic:=/rec/color/camera_info",
        "detections_topic:=/rec/detections",
        "object_pose_topic:=/rec/object_pose",
        "markers_topic:=/rec/markers",
        "debug_image_topic:=/rec/debug_image",
        "action_namespace:=rec",
        "detection.score_threshold:=0.15",
        f"record.path:={bag}",
    )
    ros_client.wait_for_node_ready(node)
    detections = ros_client.subscribe(Detection2DArray, "/rec/detections")
    camera = SampleCamera(ros_client.node, sample_frame()[0], prefix="/rec")
    for _ in range(30):
        camera.publish()
        if len(detections) >= 3:
            break
        time.sleep(0.2)
    wait_until(lambda: len(detections) >= 3, 10, "detections")
    assert proc.stop() == 0, proc.log()[-3000:]  # closes the bag
    from rosbags.highlevel import AnyReader

    from vlaskills.sources.bags import typestore

    with AnyReader([bag], default_typestore=typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/rec/color/image_raw"] >= 3 and counts["/rec/color/camera_info"] >= 3
    assert counts["/rec/detections"] >= 3
    args = {"query": "the motorcycle"}
    replayed = list(replay(bag, offline, "find_object", args, max_frames=2))
    payloads = [envelope("find_object", r.outcome) for r in replayed]
    assert [p["ok"] for p in payloads] == [True, True], payloads[0]
    assert {p["result"]["target"]["label"] for p in payloads} == {"motorcycle"}
