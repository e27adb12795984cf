"""One ROS 2 action server per skill in :data:`vlaskills.skills.registry.SKILLS`.

``<action_namespace>/<skill>`` (default ``vlaskills/find_object``, ...) with the
types of ``vlaskills_interfaces/action`` (FindObject, LocalizePose, ...). A goal
carries the skill's arguments under their own names (``query``,
``description``, ``box``, ``max_opening``) plus ``overrides``, ``fresh_frame``,
``timeout`` and ``camera`` (a name of the node's ``cameras``; empty: the default,
first one; an unknown name: INVALID_INPUT naming the cameras; the result's
``camera`` says which served it, ``header.frame_id`` is its optical frame).
The skill runs on the latest synchronised frame when it is at most
``max_frame_age`` seconds old (or, with ``fresh_frame``, on the first frame
that arrives after the goal), waiting up to ``timeout`` seconds (0: the
``frame_timeout`` parameter) — else STALE_INPUT, naming only the inputs that
skill needs and what is wrong with them now. A skill that needs no depth
(find_object, verify_object, ground_query) runs on the latest colour image alone
when there is no fresh colour+depth pair (depth stopped, or does not pair).

Feedback: ``waiting_for_frame``, ``running``, then each stage of the skill as it
starts (``load``, ``model``, ``segment``, ``pose``, ...). A cancel stops the run
at the next stage: CANCELED with failure code CANCELLED. Terminal states:
SUCCEEDED (``success`` true), ABORTED (a structured failure: NOT_FOUND, ...),
CANCELED. The result's ``result_json`` is the envelope (:mod:`vlaskills.serving.envelope`,
with its ``contract_version``).
"""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from rclpy.action import ActionServer, CancelResponse, GoalResponse

from ..failures import FailureCode, InputError, SkillFailure
from ..hints import Hint
from ..serving import envelope
from ..serving.server import SkillServer
from ..skills.registry import SKILLS, Outcome
from ..types import Frame
from .inputs import CameraInputs
from .instances import instances_of, target_of
from .messages import action_result, header, outcome_objects
from .outputs import Outputs
from .params import NodeSettings
from .runner import node_inactive

__all__ = ["SkillActions", "SkillHost", "action_type_name", "goal_arguments", "pick_camera"]


def action_type_name(skill: str) -> str:
    """find_object → FindObject (the vlaskills_interfaces action of a skill)."""
    return "".join(part.capitalize() for part in skill.split("_"))


def goal_arguments(skill: str, goal: Any) -> dict[str, Any]:
    """The skill's typed arguments read from the goal's fields of the same names."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(SKILLS[skill].args):
        value = getattr(goal, f.name)
        if not isinstance(value, (str, bool, int, float)):
            value = [float(v) for v in value]  # float64[] arrives as array/ndarray
        out[f.name] = value
    return out


_WAIT_LONGER = Hint.fix_input("wait longer: raise the goal's timeout", "timeout")


@dataclass(frozen=True)
class _FrameAsk:
    """The goal fields the frame wait reads, for :meth:`SkillActions.wait_for_frame`."""

    fresh_frame: bool
    timeout: float


def _quiet(stage: str) -> None:
    """No feedback channel: the stages go nowhere."""


class SkillHost(Protocol):
    """What the action servers read from the node at each goal (it changes on reconfigure)."""

    inputs: CameraInputs | None
    outputs: Outputs | None
    settings: NodeSettings | None

    @property
    def runner(self) -> SkillServer | None: ...

    @property
    def active(self) -> bool: ...

    def camera_names(self) -> list[str]: ...

    def camera_inputs(self, name: str = "") -> CameraInputs: ...


def pick_camera(host: SkillHost, name: str) -> CameraInputs | SkillFailure:
    """The inputs of the goal's camera ('' = the default one); an unknown name is
    INVALID_INPUT naming the cameras there are."""
    try:
        return host.camera_inputs(name)
    except InputError as exc:
        known = host.camera_names()
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            exc.message,
            {"camera": name, "cameras": known},
            (Hint.fix_input(f"name one of the cameras: {', '.join(known)}", "camera"),),
        )


class SkillActions:
    """The action servers. Made once, on the first configure, and kept until the node is
    destroyed: rclpy's ActionServer.destroy() races an executor that is spinning (its
    wait set still holds the server: "action server pointer is invalid"). Goals that
    arrive while the node is not active end with BACKEND_UNAVAILABLE."""

    def __init__(self, node: Any, host: SkillHost, namespace: str, callback_group: Any) -> None:
        import vlaskills_interfaces.action as interfaces

        self.node = node
        self.host = host
        self._cancels: dict[bytes, threading.Event] = {}
        self._lock = threading.Lock()
        self.servers = []
        namespace = namespace.strip("/")
        for skill in SKILLS:
            action_type = getattr(interfaces, action_type_name(skill))
            name = f"{namespace}/{skill}" if namespace else skill
            self.servers.append(
                ActionServer(
                    node,
                    action_type,
                    name,
                    execute_callback=self._executor(skill, action_type),
                    goal_callback=self._on_goal,
                    cancel_callback=self._on_cancel,
                    callback_group=callback_group,
                )
            )

    def destroy(self) -> None:
        self.cancel_all()
        for server in self.servers:
            server.destroy()
        self.servers = []

    def cancel_all(self) -> None:
        """Stop every running goal at its next stage (deactivate, shutdown)."""
        with self._lock:
            for event in self._cancels.values():
                event.set()

    def _on_goal(self, goal_request: Any) -> GoalResponse:
        with self._lock:
            busy = len(self._cancels)
        settings = self.host.settings
        if settings is not None and busy >= settings.max_active_goals:
            self.node.get_logger().warning(
                f"rejecting a goal: {busy} goals are active (max_active_goals)"
            )
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle: Any) -> CancelResponse:
        with self._lock:
            event = self._cancels.get(bytes(goal_handle.goal_id.uuid))
        if event is not None:
            event.set()
        return CancelResponse.ACCEPT

    def _executor(self, skill: str, action_type: Any) -> Callable[[Any], Any]:
        def execute(goal_handle: Any) -> Any:
            key = bytes(goal_handle.goal_id.uuid)
            cancel = threading.Event()
            with self._lock:
                self._cancels[key] = cancel
            try:
                return self._execute(skill, action_type, goal_handle, cancel)
            finally:
                with self._lock:
                    self._cancels.pop(key, None)

        return execute

    def _execute(self, skill: str, action_type: Any, goal_handle: Any, cancel: threading.Event):
        started = time.monotonic()
        host = self.host
        runner, inputs, outputs, settings = host.runner, host.inputs, host.outputs, host.settings
        goal = goal_handle.request

        def feedback(stage: str) -> None:
            fb = action_type.Feedback()
            fb.stage, fb.elapsed = stage, time.monotonic() - started
            goal_handle.publish_feedback(fb)

        camera: Frame | None = None
        camera_name = ""  # the camera the goal was served from, once known
        timings = SkillServer.context(cancel, feedback)
        picked = pick_camera(host, str(goal.camera)) if inputs is not None else None
        if not host.active or runner is None or inputs is None or settings is None:
            outcome: Outcome = node_inactive(self.node.get_fully_qualified_name())
        elif isinstance(picked, SkillFailure):
            outcome = picked
        else:
            inputs = picked or inputs
            camera_name = inputs.settings.name
            got = self._frame(goal, inputs, settings, cancel, feedback, SKILLS[skill].needs_depth)
            if isinstance(got, SkillFailure):
                outcome = got
            else:
                camera = got
                feedback("running")
                outcome = runner.run(
                    skill,
                    camera,
                    goal_arguments(skill, goal),
                    list(goal.overrides),
                    timings,
                )
                if isinstance(outcome, SkillFailure) and outcome.code is FailureCode.NO_CAMERA_INFO:
                    outcome = dataclasses.replace(
                        outcome,
                        message=f"{outcome.message}: {inputs.camera_info_problem()}",
                        evidence={**outcome.evidence, "inputs": inputs.status()},
                    )
        succeeded = not isinstance(outcome, SkillFailure)
        if succeeded and camera is not None and outputs is not None and runner is not None:
            # a goal's objects are published without track ids (the tracker follows
            # continuous mode's stream)
            objects = instances_of(camera, outcome_objects(outcome), runner.config.pose)
            target = target_of(runner.perception, camera, objects, self.node.get_logger())
            outputs.publish_outcome(camera, outcome, objects, target)
        head = header(camera.stamp_ns, camera.frame_id) if camera is not None else header(0, "")
        result_json = json.dumps(envelope(skill, outcome, timings.rounded()), default=str)
        result = action_result(action_type.Result, outcome, head, result_json)
        result.camera = camera_name
        cancelled = isinstance(outcome, SkillFailure) and outcome.code is FailureCode.CANCELLED
        if cancelled and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif isinstance(outcome, SkillFailure):
            goal_handle.abort()
        else:
            goal_handle.succeed()
        return result

    def wait_for_frame(
        self,
        inputs: CameraInputs,
        settings: NodeSettings,
        *,
        fresh: bool = False,
        timeout: float = 0.0,
        needs_depth: bool = True,
        cancel: threading.Event | None = None,
        retry: Hint = _WAIT_LONGER,
    ) -> Frame | SkillFailure:
        """A goal's frame wait for a caller without a goal (``vlaskills ros --mcp``):
        ``fresh`` as the goal's ``fresh_frame``, ``timeout`` as its ``timeout`` (0: the
        ``frame_timeout`` parameter); ``retry``: STALE_INPUT's hint to try again, in the
        caller's terms."""
        ask = _FrameAsk(fresh, timeout)
        cancel = cancel or threading.Event()
        return self._frame(ask, inputs, settings, cancel, _quiet, needs_depth, retry)

    def _frame(
        self,
        goal: Any,
        inputs: CameraInputs,
        settings: NodeSettings,
        cancel: threading.Event,
        feedback: Callable[[str], None],
        needs_depth: bool = True,
        retry: Hint = _WAIT_LONGER,
    ) -> Frame | SkillFailure:
        slot = inputs.slot
        # a skill without depth may fall back to the colour image alone
        alone = None if needs_depth else inputs.color_slot
        max_age = settings.max_frame_age
        timeout = float(goal.timeout) if goal.timeout > 0 else settings.frame_timeout

        # a colour image waits this long for its depth pair before it is used alone
        grace = inputs.settings.slop + 0.1

        def fresh(entry: Any) -> bool:
            return entry is not None and time.monotonic() - entry.received <= max_age

        def unpaired(after_seq: int) -> Frame | None:
            """The newest colour image after ``after_seq`` whose pair did not come."""
            single = alone.peek() if alone is not None else None
            if single is None or single.seq <= after_seq:
                return None
            if time.monotonic() - single.received < grace:
                return None  # its pair may still come
            paired = slot.peek()
            if paired is not None and paired.value.stamp_ns >= single.value.stamp_ns:
                return None
            return single.value

        seq_at_goal = slot.seq
        alone_latest = alone.peek() if alone is not None else None
        latest = slot.latest()
        if goal.fresh_frame:
            after = seq_at_goal
            alone_after = alone_latest.seq if alone_latest is not None else 0
        else:
            if latest is not None and fresh(latest):
                return latest.value
            after = latest.seq if latest is not None else 0
            alone_after = alone_latest.seq if alone_latest is not None else 0
            if fresh(alone_latest):
                alone_after -= 1  # the latest colour image is recent enough on its own
                single = unpaired(alone_after)
                if single is not None:
                    return single
        feedback("waiting_for_frame")
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            # with a fallback, poll both slots: a pair that comes is taken at once
            wait = left if alone is None else min(left, 0.05)
            got = slot.wait_newer(after, max(wait, 0.0), stop=cancel.is_set)
            if got is not None:
                return got.value
            if cancel.is_set():
                return SkillFailure(FailureCode.CANCELLED, "cancelled while waiting for a frame")
            single = unpaired(alone_after)
            if single is not None:
                return single
            if time.monotonic() >= deadline:
                break
        status = inputs.status()
        age = status["seconds_since_last_frame"]
        seen = "no frame yet" if age is None else f"the latest frame is {age:.1f} s old"
        streams = ("color", "depth", "camera_info") if needs_depth else ("color",)
        missing = inputs.describe_missing(streams, max_age)
        needed = "colour, depth and CameraInfo" if needs_depth else "colour images"
        prefix = f"cameras.{inputs.settings.name}." if settings.listed_cameras else ""
        topics = (
            f"the {prefix}color_topic, {prefix}depth_topic and {prefix}camera_info_topic parameters"
            if needs_depth
            else f"the {prefix}color_topic parameter"
        )
        return SkillFailure(
            FailureCode.STALE_INPUT,
            f"no fresh camera frame within {timeout:.1f} s ({seen}): {missing}",
            {"inputs": status, "max_frame_age": max_age, "timeout": timeout},
            (
                Hint.advice(f"check that the camera publishes {needed}"),
                Hint.advice(f"check {topics}"),
                retry,
            ),
        )
