"""Lifecycle of the skill server: deactivate/activate, cleanup/configure, a failing configure."""

from __future__ import annotations

import json
import time

import pytest

from tests.ros.rosutil import wait_until

pytestmark = pytest.mark.usefixtures("skill_node")
NODE = "vlaskills_node"
SUCCEEDED, ABORTED = 4, 6


def find_motorcycle(client):
    """The object the default (fused) detector finds on the Middlebury frame."""
    goal = client.goal("find_object", query="the motorcycle")
    status, result, _ = client.run_goal("find_object", goal)
    return status, result


def test_deactivate_then_activate(ros_client):
    from diagnostic_msgs.msg import DiagnosticArray
    from lifecycle_msgs.msg import Transition
    from vision_msgs.msg import Detection2DArray

    detections = ros_client.subscribe(Detection2DArray, "/vision/detections")
    diagnostics = ros_client.subscribe(DiagnosticArray, "/diagnostics")
    wait_until(lambda: len(detections), 10, "detections while active")
    assert ros_client.transition(NODE, Transition.TRANSITION_DEACTIVATE)
    assert ros_client.lifecycle_state(NODE) == "inactive"
    time.sleep(0.5)
    detections.clear()
    time.sleep(1.5)
    assert len(detections) == 0  # no subscriptions, no continuous mode, no publishing
    status, result = find_motorcycle(ros_client)
    assert status == ABORTED and result.failure.code == "BACKEND_UNAVAILABLE"
    assert "activate" in result.failure.hints[0]

    def inactive_status():
        for msg in diagnostics.snapshot():
            for s in msg.status:
                if s.name.startswith(NODE) and s.message == "inactive":
                    return s
        return None

    status_msg = wait_until(inactive_status, 5, "diagnostics saying inactive")
    assert json.loads({kv.key: kv.value for kv in status_msg.values}["active"]) is False

    assert ros_client.transition(NODE, Transition.TRANSITION_ACTIVATE)
    assert ros_client.lifecycle_state(NODE) == "active"
    wait_until(lambda: len(detections), 15, "detections after activate")
    status, result = find_motorcycle(ros_client)
    assert status == SUCCEEDED and result.target.label == "motorcycle"


def test_cleanup_and_a_configure_that_fails_then_succeeds(ros_client):
    from lifecycle_msgs.msg import Transition

    assert ros_client.transition(NODE, Transition.TRANSITION_DEACTIVATE)
    assert ros_client.transition(NODE, Transition.TRANSITION_CLEANUP)
    assert ros_client.lifecycle_state(NODE) == "unconfigured"
    results = ros_client.set_parameters(NODE, **{"detector.backend": "no_such_detector"})
    assert results[0].successful  # applied on configure, which reports it
    assert not ros_client.transition(NODE, Transition.TRANSITION_CONFIGURE)
    assert ros_client.lifecycle_state(NODE) == "unconfigured"
    # back to the default, so the node serves the next tests as before
    ros_client.set_parameters(NODE, **{"detector.backend": "fusion"})
    assert ros_client.transition(NODE, Transition.TRANSITION_CONFIGURE)
    assert ros_client.transition(NODE, Transition.TRANSITION_ACTIVATE)
    assert ros_client.lifecycle_state(NODE) == "active"

    def found():
        status, result = find_motorcycle(ros_client)
        return status == SUCCEEDED and result

    result = wait_until(found, 20, "a result after reconfiguring", poll=0.5)
    assert result.target.label == "motorcycle"  # the fusion's harmonised, lower-case label
