"""Bad input keeps the node alive and is reported: broken images, wrong encodings, depth of
another size, CameraInfo missing or with a zero focal length, no frames at all, and a flood
of frames at 100 Hz (latest only: bounded queues, bounded memory, no backlog).

This module has a node of its own on /bad/* topics (actions under /bad), fed from this
process."""

from __future__ import annotations

import contextlib
import copy
import json
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from tests.ros.rosutil import start_node, wait_until
from vlaskills.ros.env import remove_shm_zombies, shm_files
from vlaskills.samples import sample_frame

NODE = "vlaskills_bad_input_node"
SUCCEEDED, ABORTED = 4, 6


@pytest.fixture(scope="module")
def bad(ros_client: Any) -> Iterator[Any]:
    """The node, a camera publishing from this process, and the node's diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from vision_msgs.msg import Detection2DArray

    from vlaskills.ros.sample_camera import SampleCamera

    before = shm_files()
    proc = start_node(
        NODE,
        "color_topic:=/bad/color/image_raw",
        "depth_topic:=/bad/aligned_depth_to_color/image_raw",
        "camera_info_topic:=/bad/color/camera_info",
        "detections_topic:=/bad/detections",
        "object_pose_topic:=/bad/object_pose",
        "markers_topic:=/bad/markers",
        "debug_image_topic:=/bad/debug_image",
        "action_namespace:=bad",
        "continuous.max_rate:=5.0",
        "diagnostics_period:=0.3",
        "max_frame_age:=0.5",
        "segmenter.backend:=box",
        "detection.score_threshold:=0.15",
    )
    ros_client.wait_for_node_ready(NODE)
    camera = SampleCamera(ros_client.node, sample_frame()[0], prefix="/bad")
    diagnostics = ros_client.subscribe(DiagnosticArray, "/diagnostics")
    detections = ros_client.subscribe(Detection2DArray, "/bad/detections")
    yield type(
        "Bad",
        (),
        {"proc": proc, "camera": camera, "diagnostics": diagnostics, "detections": detections},
    )
    assert proc.alive(), proc.log()[-3000:]
    assert proc.stop() == 0, proc.log()[-3000:]  # a clean exit on SIGINT
    zombies = remove_shm_zombies(shm_files() - before)
    # its own segments are gone; a port file (and its mutex) that a peer still running
    # here had mapped stays unlocked after the owner exits (Fast DDS reuses it): swept
    # above, and by the session's sweep
    segments = [z for z in zombies if "_port" not in z]
    assert not segments, f"the node left shared-memory segments behind: {segments}"


def status_values(bad: Any) -> dict[str, Any] | None:
    for msg in reversed(bad.diagnostics.snapshot()):
        for s in msg.status:
            if s.name.startswith(NODE):
                values = {kv.key: kv.value for kv in s.values}
                return {
                    "message": s.message,
                    "inputs": json.loads(values["inputs"]),
                    "continuous": json.loads(values.get("continuous", "null")),
                }
    return None


def reported(bad: Any, text: str, timeout: float = 5.0) -> dict[str, Any]:
    def seen():
        values = status_values(bad)
        return values if values and any(text in p for p in values["inputs"]["problems"]) else None

    return wait_until(seen, timeout, f"diagnostics reporting '{text}'")


def goal(client: Any, skill: str = "find_object", **fields: Any) -> tuple[int, Any]:
    fields.setdefault("query", "the motorcycle")  # what the fused detector finds here
    status, result, _ = client.run_goal(skill, client.goal(skill, **fields), namespace="/bad")
    return status, result


@contextlib.contextmanager
def feeding(bad: Any, rate: float = 10.0, info: Any = "good") -> Iterator[None]:
    """Good frames at ``rate`` Hz from a thread while the block runs; with the camera's
    CameraInfo, another one (``info``), or none (None)."""
    stop = threading.Event()
    cam = bad.camera
    pairs = [(cam.depth_pub, cam.depth), (cam.color_pub, cam.color)]
    if info is not None:
        pairs.insert(0, (cam.info_pub, cam.info if isinstance(info, str) else info))

    def run() -> None:
        while not stop.wait(1.0 / rate):
            send(bad, *pairs, times=1)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(5)


def send(bad: Any, *messages: tuple[Any, Any], times: int = 3) -> None:
    """Publish (publisher, message) pairs with a fresh common stamp, ``times`` times."""
    for _ in range(times):
        stamp = bad.camera.node.get_clock().now().to_msg()
        for pub, msg in messages:
            msg.header.stamp = stamp
            pub.publish(msg)
        time.sleep(0.05)


def test_no_frames_is_stale_input_naming_the_stream(ros_client, bad):
    status, result = goal(ros_client, timeout=0.5)
    assert status == ABORTED and result.failure.code == "STALE_INPUT"
    assert "nothing received on /bad/color/image_raw" in result.failure.message
    evidence = json.loads(result.failure.evidence_json)
    assert evidence["inputs"]["streams"]["color"]["received"] == 0


def test_without_camera_info_rgb_skills_work_and_3d_ones_say_why(ros_client, bad):
    with feeding(bad, info=None):
        status, result = goal(ros_client)
        assert status == SUCCEEDED and result.target.label == "motorcycle"
        assert not result.target.has_pose
        status, result = goal(ros_client, "localize_pose")
    assert status == ABORTED and result.failure.code == "NO_CAMERA_INFO"
    assert "no CameraInfo received on /bad/color/camera_info" in result.failure.message


def test_zero_focal_length_is_reported_and_refused(ros_client, bad):
    cam = bad.camera
    info = copy.deepcopy(cam.info)
    info.k = [0.0, 0.0, 320.0, 0.0, 0.0, 240.0, 0.0, 0.0, 1.0]
    with feeding(bad, info=info):
        reported(bad, "positive focal length")
        status, result = goal(ros_client, "localize_pose")
    assert result.failure.code == "NO_CAMERA_INFO" and "focal length" in result.failure.message
    # once a good CameraInfo flows again the node recovers; the first frames may still pair
    # with the old info (they race the new one), so allow the client a couple of retries
    with feeding(bad):
        for _ in range(3):
            status, result = goal(ros_client, "localize_pose", fresh_frame=True)
            if status == SUCCEEDED:
                break
            time.sleep(0.5)
    assert status == SUCCEEDED, (result.failure.code, result.failure.message)
    assert result.pose.pose.header.frame_id == "camera_color_optical_frame"


def broken(kind: str, cam: Any) -> tuple[Any, Any, str]:
    """A (publisher, message, expected report) for each kind of bad image."""
    from vlaskills.sources.conversions import image_from_array

    if kind == "step":
        msg = copy.deepcopy(cam.color)
        msg.step = msg.step - 3
        return cam.color_pub, msg, "shorter than a 640-pixel rgb8 row"
    if kind == "size":
        msg = copy.deepcopy(cam.color)
        msg.data = bytes(msg.data)[:-640]
        return cam.color_pub, msg, "image data has"
    if kind == "encoding":
        msg = copy.deepcopy(cam.color)
        msg.encoding = "yuv422"
        return cam.color_pub, msg, "unsupported image encoding 'yuv422'"
    small = np.zeros((240, 320), np.float32)
    return cam.depth_pub, image_from_array(small, "32FC1", cam.color.header), "depth is 320x240"


@pytest.mark.parametrize("kind", ["step", "size", "encoding", "depth_size"])
def test_bad_images_are_reported_and_the_node_carries_on(ros_client, bad, kind):
    cam = bad.camera
    pub, msg, text = broken(kind, cam)
    pairs = [(cam.info_pub, cam.info), (pub, msg)]
    if pub is cam.depth_pub:
        pairs.append((cam.color_pub, cam.color))
    else:
        pairs.insert(1, (cam.depth_pub, cam.depth))
    send(bad, *pairs)
    values = reported(bad, text)
    assert values["message"].startswith(("frames arrive; rejected", "no fresh frame"))
    assert bad.proc.alive() and ros_client.lifecycle_state(NODE) == "active"
    with feeding(bad):
        status, result = goal(ros_client, fresh_frame=True, timeout=5.0)
    assert status == SUCCEEDED, result.failure.message


def test_a_flood_at_100_hz_keeps_only_the_latest_frame(ros_client, bad):
    cam = bad.camera
    frames, rate = 2000, 100.0
    bad.detections.clear()
    rss = []
    start = next_time = time.monotonic()
    for i in range(frames):
        cam.publish()
        if i in (300, frames - 1):
            rss.append(bad.proc.rss_mb())
        next_time += 1.0 / rate
        time.sleep(max(0.0, next_time - time.monotonic()))
    elapsed = time.monotonic() - start
    last_stamp = time.time()
    assert elapsed < frames / rate * 1.25  # the publisher kept (about) 100 Hz
    values = wait_until(lambda: status_values(bad), 5, "diagnostics")
    time.sleep(0.7)
    values = status_values(bad)
    inputs = values["inputs"]
    # the flood reached the node's camera thread: best-effort sensor QoS (depth 2) drops
    # what arrives while the thread waits for the CPU, which the fused detector's two
    # forward passes take (measured on 2 loaded cores: 1790-1815 of 2000 with fusion,
    # 1975-1985 with mobilenet_ssd alone); camera callbacks queued behind inference
    # would lose far more
    for stream in ("color", "depth", "camera_info"):
        assert inputs["streams"][stream]["received"] >= 0.8 * frames, inputs["streams"]
    assert inputs["buffered_messages"] <= 2 * 5  # sync.queue_size per stream: no growing queue
    assert inputs["frames_overwritten"] >= 0.5 * frames  # latest only: most frames skipped
    published = len(bad.detections)
    assert published <= 5 * elapsed * 1.2 + 3  # continuous.max_rate 5 Hz, whatever arrives
    assert published >= 2 * elapsed  # and it kept working through the flood
    assert values["continuous"]["median_latency_ms"] < 500  # frame arrival → published: no backlog
    print(
        f"\nflood: {frames} frames in {elapsed:.1f} s, node RSS {rss[0]:.0f} -> {rss[1]:.0f} MiB, "
        f"{published} detections, buffered {inputs['buffered_messages']}, "
        f"overwritten {inputs['frames_overwritten']}, latency "
        f"{values['continuous']['median_latency_ms']} ms"
    )
    assert rss[1] - rss[0] < 40, f"memory grew from {rss[0]:.0f} to {rss[1]:.0f} MiB"
    with feeding(bad):
        status, result = goal(ros_client, fresh_frame=True, timeout=5.0)
    assert status == SUCCEEDED, result.failure.message
    assert result.target.label == "motorcycle"
    stamp = result.header.stamp.sec + result.header.stamp.nanosec * 1e-9
    assert stamp > last_stamp - 1.0  # the newest frame, not one queued during the flood


@contextlib.contextmanager
def feeding_without_depth(bad: Any, rate: float = 10.0) -> Iterator[None]:
    """Colour images and CameraInfo at ``rate`` Hz while the block runs: the depth stream
    has stopped."""
    stop = threading.Event()
    cam = bad.camera

    def run() -> None:
        while not stop.wait(1.0 / rate):
            send(bad, (cam.info_pub, cam.info), (cam.color_pub, cam.color), times=1)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(5)


def test_when_only_depth_stops_2d_skills_run_on_the_colour_image(ros_client, bad):
    with feeding(bad):  # (the first frames after discovery may come before CameraInfo)
        for _ in range(3):
            status, result = goal(ros_client, fresh_frame=True, timeout=5.0)
            if status == SUCCEEDED and result.target.has_pose:
                break
            time.sleep(0.5)
        assert status == SUCCEEDED and result.target.has_pose, result.failure.message
    with feeding_without_depth(bad):
        time.sleep(1.0)  # the last colour+depth pair is older than max_frame_age (0.5 s)
        # (timeouts leave room for a loaded 2-core machine: the inference, not the input,
        # is what takes the time there)
        status, result = goal(ros_client, timeout=8.0)
        assert status == SUCCEEDED, (result.failure.code, result.failure.message)
        assert result.target.label == "motorcycle" and not result.target.has_pose
        status, result = goal(ros_client, fresh_frame=True, timeout=8.0)
        assert status == SUCCEEDED, (result.failure.code, result.failure.message)
        assert not result.target.has_pose
        status, result = goal(ros_client, "verify_object", description="motorcycle", timeout=8.0)
        assert result.failure.code != "STALE_INPUT", result.failure.message
        # a skill that needs depth is refused, naming depth and only depth
        status, result = goal(ros_client, "localize_pose", timeout=0.5)
    assert status == ABORTED and result.failure.code == "STALE_INPUT"
    reason = result.failure.message.split("): ", 1)[1]
    assert reason.startswith("depth: last message"), result.failure.message
    assert "color" not in reason and "camera_info" not in reason, result.failure.message
    # and depth coming back gives poses again
    with feeding(bad):
        status, result = goal(ros_client, fresh_frame=True, timeout=5.0)
    assert status == SUCCEEDED and result.target.has_pose, result.failure.message


def test_stale_input_names_only_the_inputs_the_skill_needs_now(ros_client, bad):
    cam = bad.camera
    # old problems on every stream: a depth of another size, a zero focal length, a bad
    # colour encoding — each healed by the good frames that follow
    pub, msg, _ = broken("depth_size", cam)
    send(bad, (cam.info_pub, cam.info), (pub, msg), (cam.color_pub, cam.color))
    reported(bad, "depth is 320x240")
    info = copy.deepcopy(cam.info)
    info.k = [0.0, 0.0, 320.0, 0.0, 0.0, 240.0, 0.0, 0.0, 1.0]
    pub, msg, _ = broken("encoding", cam)
    send(bad, (cam.info_pub, info), (cam.depth_pub, cam.depth), (pub, msg))
    reported(bad, "unsupported image encoding")
    with feeding(bad):  # the first frames may still pair with the bad CameraInfo (a race)
        for _ in range(3):
            status, result = goal(ros_client, "localize_pose", fresh_frame=True, timeout=5.0)
            if status == SUCCEEDED:
                break
            time.sleep(0.5)
        assert status == SUCCEEDED, (result.failure.code, result.failure.message)
    time.sleep(1.0)  # every stream silent for longer than max_frame_age
    status, result = goal(ros_client, timeout=0.5)
    assert status == ABORTED and result.failure.code == "STALE_INPUT"
    reason = result.failure.message.split("): ", 1)[1]
    assert reason.startswith("color: last message"), result.failure.message
    for unrelated in ("depth", "camera_info", "rejected", "encoding", "focal", "320x240"):
        assert unrelated not in reason, result.failure.message
    assert "colour images" in " ".join(result.failure.hints)
    status, result = goal(ros_client, "localize_pose", timeout=0.5)
    assert status == ABORTED and result.failure.code == "STALE_INPUT"
    reason = result.failure.message.split("): ", 1)[1]
    assert "color: last message" in reason and "depth: last message" in reason, reason
    for old in ("rejected", "encoding", "focal", "320x240"):
        assert old not in reason, result.failure.message
