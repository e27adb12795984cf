"""Helpers of the ROS 2 tests: child processes (node, camera) and an rclpy test client.

Every process started here is registered and stopped by its own handle at the end
of the session (SIGINT first, so that it shuts rclpy down and frees its shared
memory; SIGKILL only as a last resort).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
_PROCS: list[Proc] = []

# the camera → base transform the sample camera latches on /tf_static: the optical frame
# (x right, y down, z forward) on a robot 5 cm ahead of and 40 cm above base_link
BASE_FRAME = "base_link"
CAMERA_TRANSLATION = (0.05, 0.0, 0.4)
CAMERA_ROTATION = (-0.5, 0.5, -0.5, 0.5)


class Proc:
    """A child process with its output in a temporary file."""

    def __init__(self, args: list[str], name: str) -> None:
        self.name = name
        self._log = tempfile.NamedTemporaryFile(prefix=f"vlaskills-{name}-", suffix=".log")
        self.popen = subprocess.Popen(
            args, stdout=self._log, stderr=subprocess.STDOUT, cwd=ROOT, env=dict(os.environ)
        )
        self._final_log: str | None = None
        _PROCS.append(self)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log(self) -> str:
        if self._final_log is not None:
            return self._final_log
        return Path(self._log.name).read_text(errors="replace")

    def rss_mb(self) -> float:
        """Resident memory of the process, MiB (from /proc)."""
        for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
        raise RuntimeError(f"no VmRSS for {self.name}")

    def stop(self, timeout: float = 20.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL; returns the exit status."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if self.popen.poll() is not None:
                break
            self.popen.send_signal(sig)
            try:
                self.popen.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        if self in _PROCS:
            _PROCS.remove(self)
        status = self.popen.returncode
        self._final_log = self.log()
        self._log.close()
        return status


def stop_all() -> None:
    for proc in list(_PROCS):
        proc.stop()


def start_node(name: str, *params: str, args: tuple[str, ...] = ()) -> Proc:
    """``python -m vlaskills.ros`` with ``-p NAME:=VALUE`` parameters."""
    command = [sys.executable, "-m", "vlaskills.ros", "--node-name", name, *args]
    for p in params:
        command += ["-p", p]
    return Proc(command, name)


def start_camera(*args: str, name: str = "camera") -> Proc:
    return Proc([sys.executable, "-m", "vlaskills.ros.sample_camera", *args], name)


def wait_until(predicate: Callable[[], Any], timeout: float, what: str, poll: float = 0.05) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


class Inbox:
    """Messages received on a topic (thread-safe)."""

    def __init__(self) -> None:
        self.messages: list[Any] = []
        self._lock = threading.Lock()

    def __call__(self, msg: Any) -> None:
        with self._lock:
            self.messages.append(msg)

    def clear(self) -> None:
        with self._lock:
            self.messages.clear()

    def snapshot(self) -> list[Any]:
        with self._lock:
            return list(self.messages)

    def __len__(self) -> int:
        with self._lock:
            return len(self.messages)


def _wait_future(future: Any, timeout: float, what: str) -> Any:
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    if not done.wait(timeout):
        raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
    return future.result()


class RosClient:
    """An rclpy node spun in a background thread, with action, service and topic helpers.

    Requests go out from the executor's own thread (:meth:`_on_executor`): rclpy's
    ActionClient.send_goal_async files the pending future *after* sending the request,
    so a fast answer processed meanwhile by a spinning thread is dropped ("Ignoring
    unexpected goal response") and the future never completes.
    """

    def __init__(self, name: str = "vlaskills_test_client") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()
        self._actions: dict[str, Any] = {}

    def _on_executor(self, fn: Callable[[], Any], what: str) -> Any:
        """Run ``fn`` on the executor thread; returns what it returned."""
        return _wait_future(self.executor.create_task(fn), 30, what)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=5)
        self._thread.join(5)
        for client in self._actions.values():
            client.destroy()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    # --- topics --------------------------------------------------------------------------
    def subscribe(self, msg_type: Any, topic: str, qos: Any = 10) -> Inbox:
        inbox = Inbox()
        self.node.create_subscription(msg_type, topic, inbox, qos)
        return inbox

    def publisher(self, msg_type: Any, topic: str, qos: Any = 10) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    # --- actions -------------------------------------------------------------------------
    def action_client(self, skill: str, namespace: str = "/vlaskills") -> Any:
        import vlaskills_interfaces.action as interfaces
        from rclpy.action import ActionClient

        from vlaskills.ros.actions import action_type_name

        name = f"{namespace}/{skill}"
        if name not in self._actions:
            action_type = getattr(interfaces, action_type_name(skill))
            self._actions[name] = ActionClient(self.node, action_type, name)
        client = self._actions[name]
        assert client.wait_for_server(timeout_sec=30), f"no action server {name}"
        return client

    def goal(self, skill: str, **fields: Any) -> Any:
        import vlaskills_interfaces.action as interfaces

        from vlaskills.ros.actions import action_type_name

        goal = getattr(interfaces, action_type_name(skill)).Goal()
        for key, value in fields.items():
            setattr(goal, key, value)
        return goal

    def run_goal(
        self,
        skill: str,
        goal: Any,
        timeout: float = 60.0,
        cancel_on_stage: str | None = None,
        namespace: str = "/vlaskills",
    ) -> tuple[int, Any, list[str]]:
        """Send ``goal``; returns (terminal status, result, feedback stages in order).

        With ``cancel_on_stage``, a cancel is requested when that feedback stage arrives.
        """
        client = self.action_client(skill, namespace)
        stages: list[str] = []
        handle_box: list[Any] = []
        cancel_sent = threading.Event()

        lock = threading.Lock()
        stage_seen = threading.Event()

        def cancel_once() -> None:
            with lock:
                if handle_box and stage_seen.is_set() and not cancel_sent.is_set():
                    cancel_sent.set()
                    handle_box[0].cancel_goal_async()

        def on_feedback(msg: Any) -> None:
            stages.append(msg.feedback.stage)
            if cancel_on_stage and msg.feedback.stage == cancel_on_stage:
                stage_seen.set()
                cancel_once()

        sent = self._on_executor(
            lambda: client.send_goal_async(goal, feedback_callback=on_feedback), "sending a goal"
        )
        handle = _wait_future(sent, 30, "goal acceptance")
        assert handle.accepted, f"{skill} goal rejected"
        with lock:
            handle_box.append(handle)
        # the stage's feedback may come before this thread holds the handle: cancel now
        self._on_executor(cancel_once, "cancelling the goal")
        pending = self._on_executor(handle.get_result_async, "asking for the result")
        response = _wait_future(pending, timeout, f"the {skill} result")
        return response.status, response.result, stages

    # --- services ------------------------------------------------------------------------
    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 30.0) -> Any:
        client = self.node.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), f"no service {name}"
            pending = self._on_executor(lambda: client.call_async(request), f"calling {name}")
            return _wait_future(pending, timeout, f"service {name}")
        finally:
            self.node.destroy_client(client)

    def lifecycle_state(self, node: str) -> str:
        from lifecycle_msgs.srv import GetState

        return str(
            self.call(GetState, f"/{node}/get_state", GetState.Request()).current_state.label
        )

    def transition(self, node: str, transition_id: int) -> bool:
        from lifecycle_msgs.srv import ChangeState

        request = ChangeState.Request()
        request.transition.id = transition_id
        return bool(self.call(ChangeState, f"/{node}/change_state", request, 60).success)

    def set_parameters(self, node: str, **values: Any) -> list[Any]:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return list(self.call(SetParameters, f"/{node}/set_parameters", request).results)

    def wait_for_node_ready(self, node: str, timeout: float = 60.0) -> None:
        """Until ``node`` is active (its lifecycle service answers 'active')."""

        def active() -> bool:
            try:
                return self.lifecycle_state(node) == "active"
            except AssertionError:
                return False

        wait_until(active, timeout, f"{node} to become active", poll=0.5)
