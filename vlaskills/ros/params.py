"""The node's ROS parameters: its own (topics, sync, rates, recording) and the vlaskills config.

Every scalar key of the vlaskills config (``config/default.yaml``) is a ROS
parameter with the same dotted name — ``detection.score_threshold``,
``segmenter.backend``, ``frames.base_frame`` — declared with the value the
config file gives it, so ``ros2 param get`` shows what is in force. A backend's
own parameters (``detector.mobilenet_ssd.threads``) go through the string-array
parameter ``overrides`` (``key=value``, as ``vlaskills --set``).

When a parameter is applied:

- *live* parameters take effect at once when set at run time: ``target_query``,
  the continuous-mode rate, frame timeouts, and every config key but the
  backends (the next frame or goal runs with it: a derived runtime shares the
  loaded models);
- the others (topics, backends, ``config_file``, ``overrides``, recording, QoS)
  are read on configure: deactivate, clean up and configure again to change them.

Topic names resolve as ROS resolves them, with the node's namespace and
``--ros-args -r`` remaps: the camera inputs default to a driver's absolute names
(``/camera/color/image_raw``: remap them to the robot's camera), the outputs to
relative ones (``vision/detections``: ``/robot1/vision/detections`` under
``-r __ns:=/robot1``, ``/vision/detections`` without a namespace).

A config parameter's description is the help and unit its field declares in
:mod:`vlaskills.config` (``config.field_help``, the text config/default.yaml's
comments are generated from), then its valid range, read from the same
declaration (``config.field_rule``); every set is checked
against it before it is accepted (:func:`check_config_values`, run by
``NodeSettings.from_values``, which the node's set-parameters callback calls):
``detection.score_threshold`` 2.0 is refused, not "successful".

Pure Python: the node declares these; tests check the mapping without rclpy.
"""

from __future__ import annotations

import array
import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import yaml

from ..config import Config, RoleConfig, field_help, field_rule, override_config, to_mapping
from ..failures import ConfigError
from ..perception.tracking import TrackerParams

__all__ = [
    "CAMERA_FIELDS",
    "DEFAULT_CAMERA",
    "NODE_PARAMS",
    "InputSettings",
    "NodeSettings",
    "ParamSpec",
    "camera_names",
    "camera_param_specs",
    "check_config_values",
    "config_overrides",
    "config_param_specs",
    "yaml_scalar",
]

DEFAULT_CAMERA = "default"  # the camera's name when only the single-camera parameters are set


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default (its type follows), description, when applied."""

    name: str
    default: Any
    description: str
    live: bool = False
    string_array: bool = False  # an empty default whose type cannot be inferred


NODE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("config_file", "", "vlaskills config YAML; empty: config/default.yaml"),
    ParamSpec(
        "overrides",
        None,
        "extra config overrides 'key=value' (e.g. 'detector.mobilenet_ssd.threads=2')",
        string_array=True,
    ),
    ParamSpec("color_topic", "/camera/color/image_raw", "colour Image (rgb8, bgr8 or mono8)"),
    ParamSpec(
        "depth_topic",
        "/camera/aligned_depth_to_color/image_raw",
        "depth Image on the colour pixels (16UC1 mm, 32FC1 m); empty: none",
    ),
    ParamSpec("camera_info_topic", "/camera/color/camera_info", "CameraInfo of the colour image"),
    ParamSpec(
        "depth_camera_info_topic",
        "",
        "CameraInfo of depth that is not on the colour pixels (its own size and frame): "
        "registered to colour with the depth -> colour transform from TF; empty: registered",
    ),
    ParamSpec("optical_frame", "", "the colour optical frame; empty: CameraInfo's frame_id"),
    ParamSpec(
        "cameras",
        None,
        "camera names, the default one first; each reads cameras.<name>.color_topic, "
        "depth_topic, camera_info_topic, depth_camera_info_topic, optical_frame; "
        "empty: one camera, 'default', from color_topic, depth_topic, ...",
        string_array=True,
    ),
    ParamSpec("depth_scale", 0.001, "metres per 16UC1 depth unit (0.001: millimetres)"),
    ParamSpec("sync.slop", 0.02, "s: largest colour/depth header stamp difference to pair"),
    ParamSpec("sync.queue_size", 5, "messages per stream held for pairing"),
    ParamSpec("qos.depth", 2, "history depth of the sensor-data (best effort) subscriptions"),
    ParamSpec("frame_timeout", 2.0, "s: how long a goal waits for a frame by default", True),
    ParamSpec("max_frame_age", 1.0, "s since arrival: older, a goal waits for a new frame", True),
    ParamSpec("target_query", "", "continuous mode: find this on every frame; empty: all", True),
    ParamSpec("continuous.enabled", True, "detect on incoming frames and publish", True),
    ParamSpec("continuous.max_rate", 10.0, "Hz: at most this many continuous detections", True),
    ParamSpec("detections_topic", "vision/detections", "vision_msgs/Detection2DArray out"),
    ParamSpec("object_pose_topic", "vision/object_pose", "geometry_msgs/PoseStamped out"),
    ParamSpec("debug_image_topic", "vision/debug_image", "annotated rgb8 Image out"),
    ParamSpec("markers_topic", "vision/markers", "visualization_msgs/MarkerArray out"),
    ParamSpec(
        "detections_3d_topic",
        "vision/detections_3d",
        "vision_msgs/Detection3DArray out: boxes from mask + depth, camera optical frame",
    ),
    ParamSpec(
        "instance_mask_topic",
        "vision/instance_mask",
        "mono16 Image out: each mask's pixels hold its track id (Detection2D.id), 0 background",
    ),
    ParamSpec(
        "publish_instance_mask", True, "publish the instance-mask image (when subscribed)", True
    ),
    ParamSpec("tracking.min_iou", 0.1, "overlap with a track's predicted box that pairs", True),
    ParamSpec(
        "tracking.max_distance",
        1.0,
        "or: centre within this many box sizes of the track's predicted centre",
        True,
    ),
    ParamSpec(
        "tracking.max_depth_gap", 0.15, "m: larger depth gaps never pair (with 3D boxes)", True
    ),
    ParamSpec("tracking.min_hits", 2, "observations before a track is confirmed", True),
    ParamSpec("tracking.max_misses", 15, "frames a confirmed track survives unseen", True),
    ParamSpec(
        "tracking.label_change_cost",
        0.5,
        "added to pairing a detection with a track of another label (label flicker)",
        True,
    ),
    ParamSpec(
        "publish_debug_image", True, "draw and publish the debug image (when subscribed)", True
    ),
    ParamSpec("action_namespace", "vlaskills", "actions are <namespace>/<skill>"),
    ParamSpec("max_active_goals", 4, "goals accepted at once (all skills); more are rejected"),
    ParamSpec(
        "target_frame",
        "",
        "poses and grasps also in this frame (e.g. base_link), the camera's transform looked "
        "up in /tf and /tf_static at each image's stamp; empty: frames.base_frame",
    ),
    ParamSpec(
        "frames.tf_static",
        False,
        "frames.base_frame through TF too (as target_frame:=<frames.base_frame>)",
    ),
    ParamSpec("record.path", "", "record inputs and outputs to this bag; empty: off"),
    ParamSpec("record.storage", "mcap", "bag storage: mcap or sqlite3"),
    ParamSpec("record.max_queue", 64, "messages buffered for the bag writer; more are dropped"),
    ParamSpec("diagnostics_period", 1.0, "s between /diagnostics messages"),
)


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def config_param_specs(config: Config) -> list[ParamSpec]:
    """A parameter per scalar config key, defaulting to ``config``'s value.

    Roles contribute ``<role>.backend`` only (a backend's parameters: ``overrides``).
    """
    specs = []
    data = to_mapping(config)
    for section, value in data.items():
        if isinstance(getattr(config, section), RoleConfig):
            about = field_help(Config, section)
            specs.append(ParamSpec(f"{section}.backend", value["backend"], about))
            continue
        if section == "model_cache":
            specs.append(ParamSpec("model_cache", value or "", field_help(Config, section)))
            continue
        for key, default in _flatten(value, f"{section}.").items():
            if isinstance(default, list):
                default = [float(v) for v in default]
            help_text = _help(config, key) or "see config/default.yaml"
            rule = _rule(config, key)
            if rule:
                help_text = f"{help_text}; {rule}"
            specs.append(ParamSpec(key, default, help_text, live=True))
    return specs


def _help(config: Config, key: str) -> str:
    """The help and unit declared on config key ``section.field`` (vlaskills.config)."""
    section, _, name = key.partition(".")
    value = getattr(config, section, None)
    if not dataclasses.is_dataclass(value) or "." in name:
        return ""
    return field_help(type(value), name)


def _rule(config: Config, key: str) -> str:
    """The declared valid range of config key ``section.field`` ("" if none is declared)."""
    section, _, name = key.partition(".")
    value = getattr(config, section, None)
    if not dataclasses.is_dataclass(value) or "." in name:
        return ""
    return field_rule(type(value), name)


def check_config_values(values: Mapping[str, Any]) -> None:
    """Refuse config-key parameter values outside their declared ranges (ConfigError).

    ``values``: parameter name → value, as the node holds them with a set's changes;
    the node's own parameters, ``model_cache`` and the role backends (checked against
    the registry on configure) are skipped. The config sections are built from them
    together, so cross-field rules (``pose.min_depth`` < ``pose.max_depth``) hold too.
    """
    node_names = {p.name for p in NODE_PARAMS}
    defaults = Config()
    items = []
    for name, value in values.items():
        section = name.partition(".")[0]
        if name in node_names or not dataclasses.is_dataclass(getattr(defaults, section, None)):
            continue
        if isinstance(getattr(defaults, section), RoleConfig):
            continue
        try:
            items.append(f"{name}={yaml_scalar(value)}")
        except yaml.YAMLError as exc:  # a set callback must answer, never raise
            raise ConfigError(f"parameter '{name}': not a config value: {exc}") from None
    try:
        override_config(defaults, items)
    except ConfigError as exc:
        raise ConfigError(f"parameter {exc.message.removeprefix('config key ')}") from exc


def yaml_scalar(value: Any) -> str:
    """A parameter value as the right-hand side of a ``key=value`` config override.

    Array parameters arrive from rclpy as ``array.array`` (double/integer arrays) or
    lists: they become YAML lists of plain numbers.
    """
    if isinstance(value, (list, tuple, array.array)):
        value = [v.item() if hasattr(v, "item") else v for v in value]
    return str(yaml.safe_dump(value, default_flow_style=True)).strip().removesuffix("...").strip()


def config_overrides(values: Mapping[str, Any], specs: list[ParamSpec]) -> list[str]:
    """``key=value`` overrides for the config keys among ``values`` (then ``overrides``)."""
    out = []
    for spec in specs:
        if spec.name not in values:
            continue
        value = values[spec.name]
        if spec.name == "model_cache":
            if value:
                out.append(f"model_cache={yaml_scalar(value)}")
            continue
        out.append(f"{spec.name}={yaml_scalar(value)}")
    out.extend(str(item) for item in values.get("overrides") or ())
    return out


@dataclass(frozen=True)
class InputSettings:
    """Where frames come from and how they are paired (the node's and replay's)."""

    color_topic: str
    depth_topic: str = ""  # empty: colour only
    camera_info_topic: str = ""
    depth_scale: float = 0.001  # metres per 16UC1 unit
    slop: float = 0.02  # seconds
    queue_size: int = 5
    qos_depth: int = 2
    # set: depth has its own CameraInfo (size, frame) and is registered to colour
    depth_camera_info_topic: str = ""
    optical_frame: str = ""  # overrides CameraInfo's frame_id
    name: str = DEFAULT_CAMERA


# a camera's own parameters, cameras.<name>.<field>: (field, default topic, description)
CAMERA_FIELDS: tuple[tuple[str, str, str], ...] = (
    ("color_topic", "/{name}/color/image_raw", "colour Image (rgb8, bgr8 or mono8)"),
    (
        "depth_topic",
        "/{name}/aligned_depth_to_color/image_raw",
        "depth Image (16UC1 mm, 32FC1 m); empty: none",
    ),
    ("camera_info_topic", "/{name}/color/camera_info", "CameraInfo of the colour image"),
    (
        "depth_camera_info_topic",
        "",
        "CameraInfo of unregistered depth (registered to colour with TF); empty: registered",
    ),
    ("optical_frame", "", "the colour optical frame; empty: CameraInfo's frame_id"),
)
_CAMERA_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def camera_param_specs(name: str) -> list[ParamSpec]:
    """The parameters of camera ``name`` (declared by the node for each name in ``cameras``)."""
    return [
        ParamSpec(f"cameras.{name}.{field}", default.format(name=name), f"{name}: {about}")
        for field, default, about in CAMERA_FIELDS
    ]


def camera_names(value: Any) -> list[str]:
    """The ``cameras`` parameter checked: unique names of letters, digits and _ (ConfigError)."""
    names = [str(n) for n in value or ()]
    for n in names:
        if not _CAMERA_NAME.fullmatch(n):
            raise ConfigError(
                f"parameter 'cameras': expected names of letters, digits and _, got {n!r}"
            )
    if len(set(names)) != len(names):
        raise ConfigError(f"parameter 'cameras': names must be unique, got {names}")
    return names


def _cameras(v: Mapping[str, Any], base: InputSettings) -> tuple[InputSettings, ...]:
    """Each listed camera's settings (the shared sync, QoS and depth scale of ``base``)."""
    out = []
    for name in camera_names(v.get("cameras")):
        fields: dict[str, Any] = {}
        for field, default, _ in CAMERA_FIELDS:
            fields[field] = str(v.get(f"cameras.{name}.{field}", default.format(name=name)))
        if not fields["color_topic"]:
            raise ConfigError(
                f"parameter 'cameras.{name}.color_topic': expected a topic name, got ''"
            )
        out.append(dataclasses.replace(base, name=name, **fields))
    return tuple(out)


def _tracker_params(v: Mapping[str, Any]) -> TrackerParams:
    names = {
        "min_iou": "tracking.min_iou",
        "max_distance": "tracking.max_distance",
        "max_depth_gap_m": "tracking.max_depth_gap",
        "min_hits": "tracking.min_hits",
        "max_misses": "tracking.max_misses",
        "label_change_cost": "tracking.label_change_cost",
    }
    counts = ("min_hits", "max_misses")
    values: dict[str, Any] = {
        f: (int if f in counts else float)(v[name]) for f, name in names.items()
    }
    try:
        return TrackerParams(**values)
    except (TypeError, ValueError) as exc:
        field = str(exc).partition(":")[0]
        name = names.get(field, "tracking")
        raise ConfigError(f"parameter '{name}': {str(exc).partition(': ')[2] or exc}") from None


@dataclass(frozen=True)
class NodeSettings:
    """The node's own parameters, typed and checked (ConfigError names a bad one)."""

    config_file: str
    color_topic: str
    depth_topic: str
    camera_info_topic: str
    depth_scale: float
    slop: float
    queue_size: int
    qos_depth: int
    frame_timeout: float
    max_frame_age: float
    target_query: str
    continuous: bool
    max_rate: float
    detections_topic: str
    object_pose_topic: str
    debug_image_topic: str
    markers_topic: str
    detections_3d_topic: str
    instance_mask_topic: str
    publish_instance_mask: bool
    tracking: TrackerParams
    publish_debug_image: bool
    action_namespace: str
    max_active_goals: int
    target_frame: str
    tf_static: bool
    record_path: str
    record_storage: str
    record_max_queue: int
    diagnostics_period: float
    depth_camera_info_topic: str = ""
    optical_frame: str = ""
    listed_cameras: tuple[InputSettings, ...] = ()  # from ``cameras``; empty: the one camera

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> NodeSettings:
        settings = cls(
            config_file=str(v["config_file"]),
            color_topic=str(v["color_topic"]),
            depth_topic=str(v["depth_topic"]),
            camera_info_topic=str(v["camera_info_topic"]),
            depth_scale=float(v["depth_scale"]),
            slop=float(v["sync.slop"]),
            queue_size=int(v["sync.queue_size"]),
            qos_depth=int(v["qos.depth"]),
            frame_timeout=float(v["frame_timeout"]),
            max_frame_age=float(v["max_frame_age"]),
            target_query=str(v["target_query"]),
            continuous=bool(v["continuous.enabled"]),
            max_rate=float(v["continuous.max_rate"]),
            detections_topic=str(v["detections_topic"]),
            object_pose_topic=str(v["object_pose_topic"]),
            debug_image_topic=str(v["debug_image_topic"]),
            markers_topic=str(v["markers_topic"]),
            detections_3d_topic=str(v["detections_3d_topic"]),
            instance_mask_topic=str(v["instance_mask_topic"]),
            publish_instance_mask=bool(v["publish_instance_mask"]),
            tracking=_tracker_params(v),
            publish_debug_image=bool(v["publish_debug_image"]),
            action_namespace=str(v["action_namespace"]),
            max_active_goals=int(v["max_active_goals"]),
            target_frame=str(v["target_frame"]).lstrip("/"),
            tf_static=bool(v["frames.tf_static"]),
            record_path=str(v["record.path"]),
            record_storage=str(v["record.storage"]),
            record_max_queue=int(v["record.max_queue"]),
            diagnostics_period=float(v["diagnostics_period"]),
            depth_camera_info_topic=str(v.get("depth_camera_info_topic", "")),
            optical_frame=str(v.get("optical_frame", "")),
        )
        settings = dataclasses.replace(settings, listed_cameras=_cameras(v, settings.inputs))
        settings.check()
        check_config_values(v)
        return settings

    @property
    def inputs(self) -> InputSettings:
        return InputSettings(
            self.color_topic,
            self.depth_topic,
            self.camera_info_topic,
            self.depth_scale,
            self.slop,
            self.queue_size,
            self.qos_depth,
            self.depth_camera_info_topic,
            self.optical_frame,
        )

    @property
    def cameras(self) -> tuple[InputSettings, ...]:
        """Every camera, the default first: those of ``cameras``, else the one of
        ``color_topic``, ``depth_topic``, ... (named ``default``)."""
        return self.listed_cameras or (self.inputs,)

    def check(self) -> None:
        positive = {
            "depth_scale": self.depth_scale,
            "frame_timeout": self.frame_timeout,
            "max_frame_age": self.max_frame_age,
            "continuous.max_rate": self.max_rate,
            "diagnostics_period": self.diagnostics_period,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"parameter '{name}': expected a positive number, got {value}")
        if not (math.isfinite(self.slop) and self.slop >= 0):
            raise ConfigError(f"parameter 'sync.slop': expected seconds >= 0, got {self.slop}")
        for name, count in (
            ("sync.queue_size", self.queue_size),
            ("qos.depth", self.qos_depth),
            ("max_active_goals", self.max_active_goals),
            ("record.max_queue", self.record_max_queue),
        ):
            if count < 1:
                raise ConfigError(f"parameter '{name}': expected at least 1, got {count}")
        if not self.color_topic:
            raise ConfigError("parameter 'color_topic': expected a topic name, got ''")
        if self.record_storage not in ("mcap", "sqlite3"):
            raise ConfigError(
                f"parameter 'record.storage': expected mcap or sqlite3, got {self.record_storage!r}"
            )
