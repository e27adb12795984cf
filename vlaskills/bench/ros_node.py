"""What the ROS benches share: the node in a child process, and this process's client.

- :func:`loopback_env`: DDS on the loopback (:mod:`vlaskills.ros.env`) for the node and
  for this process's rclpy alike (the same domain and profile);
- :class:`NodeProcess`: ``python -m vlaskills.ros`` on a topic prefix of its own, its
  stderr kept for the error a bench raises when the node dies or does not serve;
- :class:`BenchClient`: a client node on an rclpy context of its own, spun on a
  thread, with a :class:`~vlaskills.ros.sample_camera.SampleCamera` on the node's
  camera topics (fed at a rate on a thread with :meth:`BenchClient.feed`, or
  published by the caller) and, when asked, a FindObject action client
  (:meth:`BenchClient.find`).

Used by :mod:`.ros` (continuous-mode latency), :mod:`.faces` (goal round trips) and
:mod:`.warm` (the first goal vs later ones). Needs the ``[ros]`` extra and the built
interfaces: rclpy is imported by the functions, so a missing extra is an ImportError
there, which the benches report as skipped.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..types import Frame

__all__ = [
    "BenchClient",
    "GoalAnswer",
    "NodeProcess",
    "camera_params",
    "goal_node_params",
    "loopback_env",
]

GOAL_NODE = "vlaskills_faces_node"  # the node FindObject goals go to (faces and warm)


def loopback_env(find_object: bool = False) -> dict[str, str]:
    """The loopback DDS environment, also set in this process (before rclpy starts).
    Imports rclpy (and the FindObject interface when ``find_object``) first: a missing
    ``[ros]`` extra or unbuilt interfaces are an ImportError before any node starts."""
    from ..ros.env import localhost_env

    env = dict(localhost_env(dict(os.environ)))
    os.environ.update(env)  # this process's rclpy must use the same domain and profile
    import rclpy  # noqa: F401

    if find_object:
        import vlaskills_interfaces.action  # noqa: F401
    return env


def camera_params(prefix: str) -> dict[str, str]:
    """The node's camera and output topics under ``prefix`` (what the SampleCamera uses)."""
    return {
        "color_topic": f"{prefix}/color/image_raw",
        "depth_topic": f"{prefix}/aligned_depth_to_color/image_raw",
        "camera_info_topic": f"{prefix}/color/camera_info",
        "detections_topic": f"{prefix}/detections",
        "object_pose_topic": f"{prefix}/object_pose",
        "markers_topic": f"{prefix}/markers",
        "debug_image_topic": f"{prefix}/debug_image",
    }


def goal_node_params(prefix: str) -> dict[str, str]:
    """A node that only answers goals: its actions under ``prefix``, no continuous mode."""
    return {
        **camera_params(prefix),
        "action_namespace": prefix.strip("/"),
        "continuous.enabled": "false",
        "publish_debug_image": "false",
    }


class NodeProcess:
    """``vlaskills ros`` in a child process with ``params`` (``-p name:=value``) and the
    vlaskills config ``config_file`` / ``overrides`` (``--config`` / ``--set``)."""

    def __init__(
        self,
        name: str,
        params: Mapping[str, str],
        config_file: str | None,
        overrides: Sequence[str],
        env: Mapping[str, str],
    ) -> None:
        command = [sys.executable, "-m", "vlaskills.ros", "--node-name", name]
        for param, value in params.items():
            command += ["-p", f"{param}:={value}"]
        if config_file:
            command += ["--config", str(config_file)]
        for item in overrides:
            command += ["--set", item]
        self.log = tempfile.TemporaryFile()
        self.popen = subprocess.Popen(
            command, env=dict(env), stdout=subprocess.DEVNULL, stderr=self.log
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def exited(self) -> bool:
        return self.popen.poll() is not None

    def log_text(self) -> str:
        """Its stderr so far."""
        self.log.seek(0)
        return self.log.read().decode(errors="replace")

    def stop(self) -> None:
        """SIGINT (a clean shutdown), killed after 15 s; the log is dropped."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(15)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        self.log.close()


@dataclass(frozen=True)
class GoalAnswer:
    """One FindObject goal: sent → result received, and what the node answered."""

    ms: float
    outcome: str  # "ok", the failure's code, or "rejected" (the goal was not accepted)
    timing_ms: dict[str, float] = field(default_factory=dict)  # the node's own stages


class BenchClient:
    """This process's rclpy side (see the module); ``close()`` when done."""

    def __init__(self, name: str, frame: Frame, prefix: str, find_object: bool = False) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from ..ros.sample_camera import SampleCamera

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.camera = SampleCamera(self.node, frame, prefix)
        self.action: Any = None
        if find_object:
            import vlaskills_interfaces.action as interfaces
            from rclpy.action import ActionClient

            self._goal_type = interfaces.FindObject.Goal
            self.action = ActionClient(self.node, interfaces.FindObject, f"{prefix}/find_object")
        self._stop = threading.Event()
        self._feeder: threading.Thread | None = None
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def feed(self, rate_hz: float) -> None:
        """Publish the camera's frame at ``rate_hz`` from a thread (every goal finds a
        fresh frame) until ``close()``."""

        def loop() -> None:
            while not self._stop.wait(1.0 / rate_hz):
                self.camera.publish()

        self._feeder = threading.Thread(target=loop, daemon=True)
        self._feeder.start()

    def wait_for_server(self, node: NodeProcess, timeout_s: float) -> None:
        """Until the node's find_object action serves; RuntimeError (with the node's
        log) when it exits or ``timeout_s`` passes first."""
        deadline = time.monotonic() + timeout_s
        while not self.action.wait_for_server(timeout_sec=1.0):
            if node.exited() or time.monotonic() > deadline:
                raise RuntimeError(f"the node did not serve: {node.log_text()[-2000:]}")

    def find(self, query: str) -> GoalAnswer:
        """A FindObject goal for ``query``, timed from sending it to its result."""
        goal = self._goal_type()
        goal.query = query
        start = time.perf_counter()
        handle = _wait(self._on_executor(lambda: self.action.send_goal_async(goal)), 60)
        if not handle.accepted:
            return GoalAnswer((time.perf_counter() - start) * 1000, "rejected")
        response = _wait(self._on_executor(handle.get_result_async), 120)
        ms = (time.perf_counter() - start) * 1000
        answer = json.loads(response.result.result_json)
        outcome = "ok" if answer.get("ok") else answer.get("failure", {}).get("code", "?")
        return GoalAnswer(ms, outcome, answer.get("timing_ms") or {})

    def close(self) -> None:
        self._stop.set()
        if self._feeder is not None:
            self._feeder.join(5)
        self.executor.shutdown()
        if self.action is not None:
            self.action.destroy()
        self.node.destroy_node()
        import rclpy

        rclpy.try_shutdown(context=self.context)

    def _on_executor(self, fn: Callable[[], Any]) -> Any:
        """``fn()`` run on the executor's thread, the one that completes the action
        client's futures; its result."""
        done = threading.Event()
        task = self.executor.create_task(fn)
        task.add_done_callback(lambda _: done.set())
        if not done.wait(60):
            raise RuntimeError("the ROS executor did not answer within 60 s")
        return task.result()


def _wait(future: Any, timeout: float) -> Any:
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    if not done.wait(timeout):
        raise RuntimeError(f"no action answer within {timeout:.0f} s")
    return future.result()
