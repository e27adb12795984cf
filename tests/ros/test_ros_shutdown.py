"""Ctrl-C and SIGTERM stop the node cleanly while continuous mode publishes at full rate:
no traceback, no "publisher's context is invalid", exit status 0 (issue 11 item 16).

The node runs in its own process on the session's sample camera (default topics), with
its outputs and actions under /shutdown so the other nodes' topics are left alone."""

from __future__ import annotations

import signal
from typing import Any

import pytest

from tests.ros.rosutil import start_node, wait_until


def _node(name: str) -> Any:
    return start_node(
        name,
        "detections_topic:=/shutdown/detections",
        "object_pose_topic:=/shutdown/object_pose",
        "markers_topic:=/shutdown/markers",
        "debug_image_topic:=/shutdown/debug_image",
        "action_namespace:=shutdown",
        "continuous.max_rate:=50.0",  # as fast as inference goes: a publish is always near
        "target_query:=the motorcycle",  # find + pose + markers: every publisher in use
        "detection.score_threshold:=0.15",
        "segmenter.backend:=box",
    )


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_publishing_stops_cleanly(ros_client, camera, sig):
    from vision_msgs.msg import Detection2DArray

    name = f"vlaskills_shutdown_{sig.name.lower()}"
    detections = ros_client.subscribe(Detection2DArray, "/shutdown/detections")
    proc = _node(name)
    try:
        ros_client.wait_for_node_ready(name)
        wait_until(lambda: len(detections) >= 3, 60, "continuous detections from the node")
        count = len(detections)
        # the signal must come while it publishes: right after a new detection arrives
        # (waiting for one, not a fixed time, so a slow machine's rate does not matter)
        wait_until(lambda: len(detections) > count, 30, "continuous mode to keep publishing")
        proc.popen.send_signal(sig)
        status = proc.popen.wait(30)
    finally:
        if proc.alive():
            proc.stop()
    log = proc.log()
    assert status == 0, log[-3000:]
    assert "Traceback" not in log, log[-3000:]
    assert "context is invalid" not in log, log[-3000:]
    assert "continuous mode failed" not in log, log[-3000:]
    assert "did not stop within its timeout" not in log, log[-3000:]
    proc.stop()  # unregisters it (already exited)
