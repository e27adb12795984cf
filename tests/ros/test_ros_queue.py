"""Goals share the node's inference queue: a goal cancelled while it waits never runs."""

from __future__ import annotations

import json
import threading

import pytest

from tests.ros.rosutil import _wait_future, wait_until

pytestmark = pytest.mark.usefixtures("skill_node")

CANCELED = 5  # action_msgs/GoalStatus


def test_a_goal_cancelled_while_queued_never_runs(ros_client):
    # the long goal: "the largest object" segments every candidate, here with GrabCut
    # (about a second a box) over everything above 0.05, so it holds the models for
    # seconds while the second goal waits, however quiet the machine
    long_client = ros_client.action_client("ground_query")
    long_goal = ros_client.goal(
        "ground_query",
        query="the largest object",
        overrides=["segmenter.backend=grabcut", "detection.score_threshold=0.05"],
    )
    long_stages: list[str] = []
    sent = ros_client._on_executor(
        lambda: long_client.send_goal_async(
            long_goal, feedback_callback=lambda m: long_stages.append(m.feedback.stage)
        ),
        "sending the long goal",
    )
    long_handle = _wait_future(sent, 30, "the long goal's acceptance")
    assert long_handle.accepted
    try:
        # it holds the models now (a stage of the skill itself has started)
        wait_until(lambda: "segment" in long_stages, 60, "the long goal's segment stage")
        goal = ros_client.goal("find_object", query="the motorcycle")
        status, result, stages = ros_client.run_goal("find_object", goal, cancel_on_stage="running")
    finally:
        done = threading.Event()
        ros_client._on_executor(long_handle.cancel_goal_async, "cancelling the long goal")
        pending = ros_client._on_executor(long_handle.get_result_async, "the long result")
        pending.add_done_callback(lambda _: done.set())
        done.wait(60)
    assert status == CANCELED, (status, stages, result.failure.message)
    assert result.failure.code == "CANCELLED" and not result.success
    assert "queued" in result.failure.message  # it left the queue, it was not stopped mid-run
    # no stage of the skill ever started (a goal may wait for a frame first)
    assert "running" in stages and set(stages) <= {"waiting_for_frame", "running"}, stages
    assert json.loads(result.result_json)["failure"]["code"] == "CANCELLED"
