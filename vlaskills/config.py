"""Typed configuration, loaded from ``config/*.yaml`` plus ``--set key=value`` overrides.

One mechanism builds every section and every backend's parameters: a frozen
dataclass is filled from a mapping by :func:`~vlaskills.schema.build`, which rejects
unknown keys and wrongly typed values with an error that names the dotted key.

Each section field declares its valid range once, in its metadata
(:func:`ranged`, :func:`one_of`); the section's ``__post_init__`` enforces it,
so a value out of range is refused however it arrives: the YAML file, the
command line's ``--set``, MCP ``set``, a ROS goal's ``overrides`` or a ROS
parameter, a tree leaf's ``overrides`` or a dataclass built in Python.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .failures import ConfigError
from .resources import data_dir
from .schema import (
    Checked,
    FieldValueError,
    RoleConfig,
    build,
    check_fields,
    doc,
    field_help,
    field_rule,
    one_of,
    ranged,
    short,
)

__all__ = [
    "Config",
    "DetectionConfig",
    "FrameCacheConfig",
    "FramesConfig",
    "GraspConfig",
    "GroundingConfig",
    "PoseConfig",
    "RoleConfig",
    "SegmentationConfig",
    "ServingConfig",
    "VerificationConfig",
    "ZoomConfig",
    "build",
    "default_config_path",
    "field_help",
    "field_rule",
    "load_config",
    "override_config",
]


@dataclass(frozen=True)
class DetectionConfig(Checked):
    """Thresholds applied by the core to every detector's candidates."""

    score_threshold: float = ranged(
        0.3, 0.0, 1.0, help="found only at or above this (calibrated) score (docs/detectors.md)"
    )
    evidence_threshold: float = ranged(
        0.15, 0.0, 1.0, help='weaker detections are still reported as "seen" evidence'
    )
    nms_iou: float = ranged(0.45, 0.0, 1.0, lo_open=True, help="class-aware NMS overlap")
    max_detections: int = ranged(20, 1, 10_000, help="candidates kept per frame, best first")


@dataclass(frozen=True)
class ZoomConfig:
    """A second, tiled look when the full-frame pass did not find the query (small objects)."""

    enabled: bool = doc(True, help="take the second look at all")
    grid: int = doc(2, help="tiles per side, 2 to 6")
    overlap: float = doc(
        0.2, help="of a tile's size, in [0, 0.5): an object on a seam is whole in one tile"
    )
    budget_ms: float = doc(
        300.0, help="tiles start only while the time spent fits this budget", unit="ms"
    )

    def __post_init__(self) -> None:
        if not 2 <= self.grid <= 6:
            raise ValueError(f"grid: expected 2 to 6 tiles per side, got {self.grid}")
        if not 0.0 <= self.overlap < 0.5:
            raise ValueError(f"overlap: expected a fraction in [0, 0.5), got {self.overlap}")
        if not 0.0 <= self.budget_ms <= 60_000.0:
            raise ValueError(f"budget_ms: expected 0 to 60000 ms, got {self.budget_ms}")


@functools.lru_cache(maxsize=4)
def _registered_segmenters(blocked: str) -> tuple[str, ...]:
    from .backends import Role  # late: plugins import this module
    from .plugins import Registry

    return tuple(info.name for info in Registry.discover().by_role(Role.SEGMENTER))


def _segmenter_names() -> tuple[str, ...]:
    """The registered segmenters (built-in and entry points); ``box`` is always one."""
    names = _registered_segmenters(os.environ.get("VLASKILLS_DISABLE_PLUGINS", ""))
    return names if "box" in names else ("box", *names)


@dataclass(frozen=True)
class SegmentationConfig(Checked):
    """When to distrust a mask and fall back to another segmenter (the plain box by default)."""

    min_mask_fraction: float = ranged(
        0.05, 0.0, 1.0, help="smaller masks (of the box area) fall back"
    )
    fallback: str = one_of("box", _segmenter_names, help="the registered segmenter to fall back to")
    candidates: str = one_of(
        "target",
        lambda: ("target", "all"),
        help="find_object masks: target (the others carry their box, mask_source box) or all; "
        "ground_query always segments all (its colour, relation and size steps compare masks)",
    )


@dataclass(frozen=True)
class PoseConfig(Checked):
    """Depth filtering and fitting parameters for 6D pose from mask + depth."""

    min_depth: float = ranged(
        0.1, 0.0, 1000.0, help="closer readings are sensor artefacts", unit="m"
    )
    max_depth: float = ranged(
        10.0, 0.0, 1000.0, lo_open=True, help="farther objects are OUT_OF_RANGE", unit="m"
    )
    outlier_mad_k: float = ranged(
        3.0, 0.0, 1000.0, lo_open=True, help="robust sigmas (1.4826 * MAD) of depth kept"
    )
    min_points: int = ranged(30, 1, 10_000_000, help="fewer valid points: DEPTH_INVALID")
    min_valid_fraction: float = ranged(
        0.05, 0.0, 1.0, help="of the mask's pixels, with valid depth"
    )
    max_points: int = ranged(
        20000, 1, 10_000_000, help="larger masks are subsampled for PCA (deterministic stride)"
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.min_depth < self.max_depth:
            raise FieldValueError(
                "max_depth",
                f"expected more than min_depth ({self.min_depth:g} m), got {self.max_depth:g}",
            )


@dataclass(frozen=True)
class VerificationConfig(Checked):
    """Contrastive verification: the description must beat every alternative by a margin."""

    min_margin: float = ranged(
        0.1, 0.0, 1.0, help="the description's probability minus the best alternative's"
    )


@dataclass(frozen=True)
class GroundingConfig(Checked):
    """Choosing one object when the query says "the" and several remain."""

    ambiguity_margin: float = ranged(
        0.1, 0.0, 1.0, help='"the cup" with two cups scoring within this: AMBIGUOUS'
    )


@dataclass(frozen=True)
class FrameCacheConfig(Checked):
    """Per-frame results (detections, masks) shared by skills called on the same frame."""

    size: int = ranged(
        8,
        0,
        256,
        help="results kept (a frame's detections, its masks), least recently used dropped "
        "first; keyed by the frame's source + stamp (else its pixels) and the config that "
        "made them; 0: off",
    )


# a rotation this close to unit length is normalised (values rounded in a YAML file);
# farther, it is a mistake, not a rotation
QUATERNION_NORM_TOLERANCE = 1e-2


@dataclass(frozen=True)
class FramesConfig:
    """The base frame poses and grasps are also given in, and how the camera is placed in it.

    With ``base_frame`` set, poses and grasps are also given in that frame:
    p_base = R · p_camera + t, where (t, R) is the camera optical frame's pose in
    the base frame. ``camera_translation``: 3 finite numbers (metres);
    ``camera_rotation``: a unit quaternion xyzw (4 finite numbers, normalised when
    its length is within 1 % of 1). A runtime with a TF buffer
    (:mod:`vlaskills.perception.tf_buffer`; the ROS node's ``target_frame``) looks the
    transform up at each image's stamp instead, with the ``tf_*`` settings.
    """

    base_frame: str = doc(
        "", help="e.g. base_link: poses are then also given in it; empty: camera frame only"
    )
    camera_translation: tuple[float, ...] = doc(
        (0.0, 0.0, 0.0), help="camera optical frame origin in the base frame", unit="m"
    )
    camera_rotation: tuple[float, ...] = doc(
        (0.0, 0.0, 0.0, 1.0), help="its orientation in the base frame, quaternion xyzw"
    )
    # a TF buffer (the ROS node's target_frame) instead of the fixed transform above
    tf_history: float = ranged(
        10.0, 0.0, 3600.0, lo_open=True, help="TF: transforms kept per /tf edge", unit="s"
    )
    tf_tolerance: float = ranged(
        0.0,
        0.0,
        1.0,
        help="TF: an image stamp this far outside the transforms held takes the nearest one; "
        "farther is TF_UNAVAILABLE (no extrapolation)",
        unit="s",
    )
    tf_wait: float = ranged(
        0.1,
        0.0,
        10.0,
        help="TF: how long a lookup waits for a transform at least as new as the image",
        unit="s",
    )

    def __post_init__(self) -> None:
        check_fields(self)
        t, q = self.camera_translation, self.camera_rotation
        if len(t) != 3 or not all(_finite(v) for v in t):
            raise FieldValueError(
                "camera_translation", f"expected [x, y, z], 3 finite metres, got {short(t)}"
            )
        if len(q) != 4 or not all(_finite(v) for v in q):
            raise FieldValueError(
                "camera_rotation",
                f"expected a unit quaternion [qx, qy, qz, qw], 4 finite numbers, got {short(q)}",
            )
        norm = math.sqrt(sum(float(v) ** 2 for v in q))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise FieldValueError(
                "camera_rotation",
                f"expected a unit quaternion [qx, qy, qz, qw] (length 1), got {short(q)} "
                f"of length {norm:.6g}",
            )
        object.__setattr__(self, "camera_rotation", tuple(float(v) / norm for v in q))
        object.__setattr__(self, "camera_translation", tuple(float(v) for v in t))


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# no parallel gripper opens or reaches farther than this (metres)
MAX_GRIPPER_METRES = 10.0


@dataclass(frozen=True)
class GraspConfig(Checked):
    """A parallel-jaw gripper and how grasps are placed."""

    max_opening: float = ranged(
        0.085,
        0.0,
        MAX_GRIPPER_METRES,
        lo_open=True,
        help="between the fingers, fully open (a 2F-85-class parallel gripper)",
        unit="m",
    )
    min_opening: float = ranged(
        0.0, 0.0, MAX_GRIPPER_METRES, help="narrower objects slip through", unit="m"
    )
    clearance: float = ranged(
        0.01, 0.0, MAX_GRIPPER_METRES, help="added to the object's width when opening", unit="m"
    )
    finger_depth: float = ranged(
        0.03,
        0.0,
        MAX_GRIPPER_METRES,
        help="how far the fingertips reach past the surface",
        unit="m",
    )
    pre_grasp_distance: float = ranged(
        0.10, 0.0, MAX_GRIPPER_METRES, help="back along the approach", unit="m"
    )
    max_reach: float = ranged(
        0.0, 0.0, 1000.0, help="from the base origin; 0: not checked", unit="m"
    )
    upright_tolerance_deg: float = ranged(
        30.0, 0.0, 90.0, help="major axis this close to vertical: a side grasp", unit="deg"
    )
    check_scene: bool = doc(
        True, help="check fingers and approach against the support and the points near the object"
    )
    finger_width: float = ranged(
        0.02, 0.0, MAX_GRIPPER_METRES, lo_open=True, help="a finger across its pad", unit="m"
    )
    finger_thickness: float = ranged(
        0.01, 0.0, MAX_GRIPPER_METRES, lo_open=True, help="a finger along the closing", unit="m"
    )
    finger_length: float = ranged(
        0.05, 0.0, MAX_GRIPPER_METRES, lo_open=True, help="a finger along the approach", unit="m"
    )
    support_margin: float = ranged(
        0.005, 0.0, MAX_GRIPPER_METRES, help="the fingers stay this far above the support", unit="m"
    )
    min_grip: float = ranged(
        0.01,
        0.0,
        MAX_GRIPPER_METRES,
        help="fingers lifted off the support still overlap this much",
        unit="m",
    )
    min_obstacle_points: int = ranged(
        10, 1, 1_000_000, help="fewer depth points of a neighbour in the gripper's way are noise"
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if self.min_opening > self.max_opening:
            raise FieldValueError(
                "min_opening",
                f"expected at most max_opening ({self.max_opening:g} m), got {self.min_opening:g}",
            )


@dataclass(frozen=True)
class ServingConfig(Checked):
    """How calls from several planners share the models (vlaskills.serving.queue)."""

    queue_length: int = ranged(
        8,
        0,
        1024,
        help="calls that may wait, first come first served, behind the running one; "
        "one more is refused at once (BACKEND_UNAVAILABLE: retry later)",
    )


@dataclass(frozen=True)
class Config:
    """The whole configuration: a backend per role, then the core's sections."""

    detector: RoleConfig = doc(RoleConfig("fusion"), help="the detector backend")
    segmenter: RoleConfig = doc(RoleConfig("u2netp"), help="the segmenter backend")
    text_matcher: RoleConfig = doc(RoleConfig("minilm"), help="the text matcher backend")
    verifier: RoleConfig = doc(RoleConfig("color"), help="the verifier backend")
    detection: DetectionConfig = DetectionConfig()
    zoom: ZoomConfig = ZoomConfig()
    frame_cache: FrameCacheConfig = FrameCacheConfig()
    segmentation: SegmentationConfig = SegmentationConfig()
    pose: PoseConfig = PoseConfig()
    verification: VerificationConfig = VerificationConfig()
    grounding: GroundingConfig = GroundingConfig()
    frames: FramesConfig = FramesConfig()
    grasp: GraspConfig = GraspConfig()
    serving: ServingConfig = ServingConfig()
    model_cache: str | None = doc(
        None, help="model cache folder; empty: $XDG_CACHE_HOME/vlaskills/models"
    )

    def role(self, name: str) -> RoleConfig:
        value = getattr(self, name)
        assert isinstance(value, RoleConfig)
        return value


def default_config_path() -> Path:
    """The packaged CPU default (``config/default.yaml`` in the repository, or in
    ``share/vlaskills/config`` of a colcon install)."""
    return data_dir("config") / "default.yaml"


def load_config(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Config:
    """Load ``path`` (default: config/default.yaml) and apply ``key=value`` overrides.

    Override values are parsed as YAML scalars (``0.4``, ``true``, ``[a, b]``).
    """
    source = Path(path) if path is not None else default_config_path()
    data: dict[str, Any] = {}
    if source.exists() or path is not None:
        shown = str(source) if len(str(source)) <= 200 else f"{str(source)[:200]}…"
        try:
            loaded = yaml.safe_load(source.read_text())
        except OSError as exc:
            raise ConfigError(f"cannot read config file {shown}: {exc.strerror}") from exc
        except yaml.YAMLError as exc:
            raise ConfigError(f"config file {shown} is not valid YAML: {exc}") from exc
        if loaded is not None and not isinstance(loaded, dict):
            raise ConfigError(f"config file {shown}: expected a mapping at the top level")
        data = loaded or {}
    for item in overrides:
        _apply_override(data, item)
    return build(Config, data, "")


def override_config(config: Config, overrides: Iterable[str]) -> Config:
    """``config`` with ``key=value`` overrides applied (validated like the command line's)."""
    data = to_mapping(config)
    for item in overrides:
        _apply_override(data, item)
    return build(Config, data, "")


def to_mapping(value: Any) -> Any:
    """A config dataclass back in its YAML layout (roles: ``backend`` beside its sections)."""
    if isinstance(value, RoleConfig):
        return {"backend": value.backend, **{k: dict(v) for k, v in value.params.items()}}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_mapping(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple):
        return list(value)
    return value


def _apply_override(data: dict[str, Any], item: str) -> None:
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(
            f"--set {short(item)}: expected key=value, e.g. detection.score_threshold=0.4"
        )
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an integer of > 4300 digits
        raise ConfigError(f"--set {short(key)}: cannot parse value {short(raw)}") from exc
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {key}: '{part}' is not a section")
        node = child
    node[parts[-1]] = value
