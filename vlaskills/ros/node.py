"""``vlaskills_node``: the ROS 2 Jazzy skill server, a lifecycle node.

Lifecycle (managed-node conventions, as yolo_ros):

- construction declares every parameter (:mod:`vlaskills.ros.params`);
- ``configure`` reads them, builds the config and runtime (cheap), creates the
  publishers, the action servers and the diagnostics timer;
- ``activate`` loads the models, subscribes to the camera, starts continuous mode;
- ``deactivate`` cancels running goals, stops continuous mode, unsubscribes and
  frees the models; ``cleanup`` destroys what configure made.

Cameras: the ``cameras`` parameter lists several (``cameras.<name>.color_topic``,
... per name: config/ros_two_cameras.yaml), each paired and validated on its own
(a :class:`~vlaskills.ros.inputs.CameraInputs` each); without it the single-camera
parameters (``color_topic``, ...) make one camera named ``default``. A goal names
its camera (empty: the first); continuous mode and /diagnostics' ``inputs`` follow
the first camera.

Threads: the camera subscriptions belong to this node (so its namespace and
remaps apply and the graph lists them), in a mutually exclusive callback group
of their own served by a thread of their own while active (their callbacks only
convert and pair frames); inference runs in the continuous worker thread and in action
goals' executor threads, one at a time (:class:`~vlaskills.serving.SkillServer`'s
lock). Spin the node with a MultiThreadedExecutor (``run_server`` does).
"""

from __future__ import annotations

import dataclasses
import functools
import traceback
from collections.abc import Callable
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter

from ..config import Config, load_config, override_config
from ..failures import BackendError, ConfigError, InputError, SkillFailure, VlaskillsError
from ..perception.tf_buffer import TfBuffer
from ..runtime import Perception
from .actions import SkillActions
from .bags import BagRecorder
from .continuous import ContinuousDetector
from .inputs import CameraInputs
from .outputs import Outputs
from .params import (
    DEFAULT_CAMERA,
    NODE_PARAMS,
    NodeSettings,
    ParamSpec,
    camera_names,
    camera_param_specs,
    config_overrides,
    config_param_specs,
    yaml_scalar,
)
from .runner import SkillRunner
from .tf import TfListener

__all__ = ["DEFAULT_CAMERA", "VlaskillsNode"]

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR
_OK, _WARN = 0, 1
Transition = Callable[[Any, LifecycleState], TransitionCallbackReturn]


def _logged(transition: Transition) -> Transition:
    """A transition that logs an unexpected exception with its traceback and returns ERROR
    (rclpy would turn it into ERROR without a word)."""

    @functools.wraps(transition)
    def wrapper(self: Any, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            return transition(self, state)
        except Exception:  # a bug: logged in full, and the node goes to error processing
            self.get_logger().error(f"{transition.__name__} raised:\n{traceback.format_exc()}")
            return ERROR

    return wrapper


class VlaskillsNode(LifecycleNode):
    """The skill server. ``node_name`` and rclpy Node keyword arguments pass through."""

    def __init__(self, node_name: str = "vlaskills_node", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._node_specs = {p.name: p for p in NODE_PARAMS}
        self._config_specs: list[ParamSpec] = []
        self._declare()
        self.settings: NodeSettings | None = None
        self.runner: SkillRunner | None = None
        self.inputs: CameraInputs | None = None  # the default camera's (the first)
        self.cameras: dict[str, CameraInputs] = {}  # every camera's, by name, default first
        self.tf: TfListener | None = None  # /tf and /tf_static, with target_frame
        self.outputs: Outputs | None = None
        self.actions: SkillActions | None = None
        self.continuous: ContinuousDetector | None = None
        self.recorder: BagRecorder | None = None
        self._timer: Any = None
        self._active = False
        # why the last configure/activate failed (run_server's exit status on autostart)
        self.failure: SkillFailure | None = None
        self._action_group = ReentrantCallbackGroup()
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    # --- parameters ----------------------------------------------------------------------
    def _declare_one(self, spec: ParamSpec) -> None:
        descriptor = ParameterDescriptor(
            description=spec.description + ("" if spec.live else " (applied on configure)"),
            dynamic_typing=isinstance(spec.default, float),  # accept 10 for 10.0
        )
        if spec.string_array:
            self.declare_parameter(spec.name, Parameter.Type.STRING_ARRAY, descriptor)
            if self.get_parameter_or(spec.name).type_ is Parameter.Type.NOT_SET:
                empty = Parameter(spec.name, Parameter.Type.STRING_ARRAY, [])
                self.set_parameters([empty])  # typed but empty, so that reads succeed
        else:
            self.declare_parameter(spec.name, spec.default, descriptor)

    def _declare(self) -> None:
        self._declare_one(self._node_specs["config_file"])
        path = str(self.get_parameter("config_file").value or "")
        try:
            defaults = load_config(path or None)
        except ConfigError as exc:  # configure fails with it; declare the built-in defaults
            self.get_logger().error(f"config_file: {exc.message}")
            defaults = Config()
        self._config_specs = config_param_specs(defaults)
        for spec in self._config_specs:
            self._declare_one(spec)
        for spec in NODE_PARAMS:
            if spec.name != "config_file":
                self._declare_one(spec)
        self._declare_cameras()

    def _declare_cameras(self) -> None:
        """Declare ``cameras.<name>.*`` for each name in ``cameras`` not declared yet (ROS
        parameters cannot nest a list of dicts); names set later: on the next configure."""
        try:
            names = camera_names(self.get_parameter("cameras").value)
        except ConfigError:  # configure reports it (NodeSettings.from_values)
            return
        for name in names:
            for spec in camera_param_specs(name):
                if spec.name not in self._node_specs:
                    self._node_specs[spec.name] = spec
                    self._declare_one(spec)

    def _values(self, changed: list[Parameter] | None = None) -> dict[str, Any]:
        names = [s.name for s in self._config_specs] + list(self._node_specs)
        values = {name: self.get_parameter(name).value for name in names}
        for p in changed or ():
            values[p.name] = p.value
        return values

    def _build_config(self, values: dict[str, Any]) -> Config:
        path = str(values["config_file"] or "") or None
        return load_config(path, config_overrides(values, self._config_specs))

    def _live(self, name: str) -> bool:
        spec = self._node_specs.get(name) or next(
            (s for s in self._config_specs if s.name == name), None
        )
        return spec is not None and spec.live

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Reject a live value that would not work; others apply on the next configure."""
        try:
            values = self._values(params)
            NodeSettings.from_values(values)
            if self.runner is not None:
                items = [
                    f"{p.name}={yaml_scalar(p.value)}"
                    for p in params
                    if self._live(p.name) and p.name not in self._node_specs
                ]
                override_config(self.runner.config, items)
        except (ConfigError, KeyError, TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        if self.settings is None or self.runner is None:
            return
        self.settings = NodeSettings.from_values(self._values())
        items = [
            f"{p.name}={yaml_scalar(p.value)}"
            for p in params
            if self._live(p.name) and p.name not in self._node_specs
        ]
        if items:
            self.runner.set_config(override_config(self.runner.config, items))
            self._tf_settings()
        later = [p.name for p in params if not self._live(p.name)]
        if later:
            self.get_logger().info(f"{', '.join(later)}: applied on the next configure")

    # --- lifecycle -----------------------------------------------------------------------
    @_logged
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.failure = None
        self._declare_cameras()
        try:
            values = self._values()
            settings = NodeSettings.from_values(values)
            config = self._build_config(values)
            tf, config = self._tf_for(settings, config)
            # unregistered depth reads its depth -> colour transform from TF too
            registering = any(c.depth_camera_info_topic for c in settings.cameras)
            tf_buffer = tf
            if tf_buffer is None and registering:
                tf_buffer = TfBuffer(config.frames.tf_history, config.frames.tf_tolerance)
            runner = SkillRunner(config, Perception(config, transforms=tf))
            recorder = None
            if settings.record_path:
                recorder = BagRecorder(
                    settings.record_path, settings.record_storage, settings.record_max_queue
                )
        except (ConfigError, InputError) as exc:
            self.get_logger().error(f"configure failed: {exc.message}")
            self.failure = exc.to_failure()
            return FAILURE
        self.settings, self.runner, self.recorder = settings, runner, recorder
        record = recorder.write if recorder is not None else None
        self.tf = None if tf_buffer is None else TfListener(tf_buffer, self.get_logger(), record)
        self.cameras = {
            camera.name: CameraInputs(camera, self.get_logger(), record, tf_buffer)
            for camera in settings.cameras
        }
        self.inputs = next(iter(self.cameras.values()))
        self.outputs = Outputs(self, settings)
        self.outputs.record = record
        self.continuous = ContinuousDetector(
            self.inputs.slot,
            runner,
            self.outputs,
            self._settings,
            self.get_logger(),
        )
        if self.actions is None:  # made once: see SkillActions
            self.actions = SkillActions(self, self, settings.action_namespace, self._action_group)
        self._timer = self.create_timer(settings.diagnostics_period, self._publish_diagnostics)
        self.get_logger().info(
            f"configured: detector {runner.config.detector.backend}, segmenter "
            f"{runner.config.segmenter.backend}; "
            + "; ".join(
                f"camera {c.name}: colour {c.color_topic}, depth {c.depth_topic or '(none)'}, "
                f"info {c.camera_info_topic or '(none)'}"
                + (f", depth info {c.depth_camera_info_topic}" if c.depth_camera_info_topic else "")
                for c in settings.cameras
            )
        )
        return super().on_configure(state)

    @_logged
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        assert self.runner is not None and self.inputs is not None and self.continuous
        try:
            self.runner.load()
            with self.runner.lock:  # one pass of every model: the first goal runs warm
                spent = self.runner.perception.warm_up()
        except VlaskillsError as exc:
            hints = " ".join(h.text for h in exc.hints)
            self.get_logger().error(f"activate failed: {exc.message} {hints}")
            self.failure = exc.to_failure()
            return FAILURE
        try:
            for camera in self.cameras.values():  # on this node: its namespace and remaps
                camera.subscribe(self)
            if self.tf is not None:
                self.tf.subscribe(self)
        except ImportError as exc:  # target_frame (TF) without tf2_msgs
            self.get_logger().error(f"activate failed: {exc}; run scripts/build_interfaces.sh")
            self.failure = BackendError(f"{exc}; run scripts/build_interfaces.sh").to_failure()
            self.runner.unload()
            return FAILURE
        self._active = True
        self.failure = None
        self.continuous.start()
        warm = ", ".join(f"{role} {ms:.0f} ms" for role, ms in spent.items())
        self.get_logger().info(f"active: models loaded and warmed ({warm}), subscribed")
        return super().on_activate(state)

    @_logged
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_activity()
        self.get_logger().info("inactive: unsubscribed, models freed")
        return super().on_deactivate(state)

    @_logged
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release()
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error(f"error in state {state.label}: releasing everything")
        self.release()
        return SUCCESS

    def _stop_activity(self) -> None:
        if not self._active:
            return
        self._active = False
        if self.actions is not None:
            self.actions.cancel_all()
        if self.continuous is not None:
            self.continuous.stop()
        for camera in self.cameras.values():
            camera.unsubscribe()
        if self.tf is not None:
            self.tf.unsubscribe()
        if self.runner is not None:
            self.runner.unload()

    def _release(self) -> None:
        """Undo configure (the action servers stay: see SkillActions)."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        if self.actions is not None:
            self.actions.cancel_all()
        if self.outputs is not None:
            self.outputs.destroy()
        if self.recorder is not None:
            self.recorder.close()
        self.outputs = self.recorder = self.continuous = None
        self.inputs = self.runner = self.tf = None
        self.cameras = {}
        self.settings = None

    def stop_activity(self) -> None:
        """Cancel running goals and stop the continuous worker and the camera thread, while
        the executor may still spin (shutdown: before the context goes away)."""
        if self.actions is not None:
            self.actions.cancel_all()
        self._stop_activity()

    def release(self) -> None:
        """Stop threads, close the bag, free the models: from any state (shutdown, Ctrl-C).
        Call it before destroy_node(), with the executor no longer spinning."""
        self._stop_activity()
        self._release()
        if self.actions is not None:
            self.actions.destroy()
            self.actions = None

    # --- helpers -------------------------------------------------------------------------
    @property
    def max_active_goals(self) -> int:
        return int(self.get_parameter("max_active_goals").value)

    def _settings(self) -> NodeSettings:
        assert self.settings is not None
        return self.settings

    @property
    def active(self) -> bool:
        return self._active

    def camera_names(self) -> list[str]:
        """The configured cameras' names, the default (first) one first; [] unconfigured."""
        return list(self.cameras)

    def camera_inputs(self, name: str = "") -> CameraInputs:
        """The inputs of camera ``name`` ('' = the default, first camera).

        InputError when the node is not configured or the name is unknown (naming the
        known cameras)."""
        if self.inputs is None:
            raise InputError("the node is not configured: no camera inputs yet")
        if not name:
            return self.inputs
        if name in self.cameras:
            return self.cameras[name]
        known = ", ".join(self.cameras)
        raise InputError(f"unknown camera {name!r}; known cameras: {known}")

    @staticmethod
    def _tf_for(settings: NodeSettings, config: Config) -> tuple[TfBuffer | None, Config]:
        """The TF buffer and the config it serves: target_frame (or frames.tf_static with
        frames.base_frame) becomes the config's base frame, looked up through TF."""
        target = settings.target_frame or (config.frames.base_frame if settings.tf_static else "")
        if not target:
            return None, config
        frames = dataclasses.replace(config.frames, base_frame=target)
        buffer = TfBuffer(frames.tf_history, frames.tf_tolerance)
        return buffer, dataclasses.replace(config, frames=frames)

    def _tf_settings(self) -> None:
        """Live frames.tf_history / tf_tolerance reach the buffer (tf_wait is read per lookup)."""
        if self.tf is not None and self.runner is not None:
            frames = self.runner.config.frames
            self.tf.buffer.history_s = frames.tf_history
            self.tf.buffer.tolerance_s = frames.tf_tolerance

    def _publish_diagnostics(self) -> None:
        if self.outputs is None or self.inputs is None or self.settings is None:
            return
        status = self.inputs.status()
        age = status["seconds_since_last_frame"]
        if not self._active:
            level, message = _OK, "inactive"
        elif age is None or age > self.settings.max_frame_age:
            level, message = _WARN, f"no fresh frame: {self.inputs.describe_missing()}"
        elif status["problems"] and any(s["rejected"] for s in status["streams"].values()):
            level, message = _WARN, f"frames arrive; rejected some: {status['problems'][-1]}"
        else:
            level, message = _OK, "frames arrive"
        values: dict[str, Any] = {"inputs": status, "active": self._active}
        if len(self.cameras) > 1:  # "inputs" is the default camera's; every camera's here
            values["cameras"] = {name: c.status() for name, c in self.cameras.items()}
        if self.continuous is not None:
            values["continuous"] = self.continuous.status()
        if self.tf is not None:
            values["tf"] = self.tf.status()
        if self.recorder is not None:
            values["recorder"] = {
                "path": str(self.recorder.path),
                "written": self.recorder.written,
                "dropped": self.recorder.dropped,
            }
        self.outputs.publish_diagnostics(f"{self.get_name()}: inputs", level, message, values)
