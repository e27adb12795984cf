"""Typed configuration, loaded from ``config/*.yaml`` plus ``--set key=value`` overrides.

One mechanism builds every section and every backend's parameters: a frozen
dataclass is filled from a mapping by :func:`build`, which rejects unknown
keys and wrongly typed values with an error that names the dotted key.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml

from .failures import ConfigError

__all__ = [
    "Config",
    "DetectionConfig",
    "FramesConfig",
    "GraspConfig",
    "GroundingConfig",
    "PoseConfig",
    "RoleConfig",
    "SegmentationConfig",
    "VerificationConfig",
    "ZoomConfig",
    "build",
    "default_config_path",
    "load_config",
    "override_config",
]

T = TypeVar("T")


@dataclass(frozen=True)
class RoleConfig:
    """Which registered backend plays a role, and parameters per backend name.

    In YAML every key beside ``backend`` names a backend of the role and holds
    its parameters, so switching backends (``--set segmenter.backend=grabcut``)
    never trips over another backend's settings::

        segmenter:
          backend: u2netp
          u2netp: {threshold: 0.5}
          grabcut: {iterations: 3}

    The registry validates each section against its backend's params dataclass.
    """

    backend: str
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    @property
    def selected_params(self) -> Mapping[str, Any]:
        return self.params.get(self.backend, {})


@dataclass(frozen=True)
class DetectionConfig:
    """Thresholds applied by the core to every detector's candidates."""

    score_threshold: float = 0.35  # candidates below this are not reported as found
    evidence_threshold: float = 0.15  # weaker ones still appear as "seen" evidence
    nms_iou: float = 0.45  # class-aware NMS overlap
    max_detections: int = 20


@dataclass(frozen=True)
class ZoomConfig:
    """A second, tiled look when the full-frame pass did not find the query (small objects)."""

    enabled: bool = True
    grid: int = 2  # tiles per side
    overlap: float = 0.2  # of a tile's size, so an object on a seam is whole in one tile
    budget_ms: float = 300.0  # tiles start only while the time spent fits this budget

    def __post_init__(self) -> None:
        if not 2 <= self.grid <= 6:
            raise ValueError(f"grid: expected 2 to 6 tiles per side, got {self.grid}")
        if not 0.0 <= self.overlap < 0.5:
            raise ValueError(f"overlap: expected a fraction in [0, 0.5), got {self.overlap}")
        if not 0.0 <= self.budget_ms <= 60_000.0:
            raise ValueError(f"budget_ms: expected 0 to 60000 ms, got {self.budget_ms}")


@dataclass(frozen=True)
class SegmentationConfig:
    """When to distrust a mask and fall back to the plain box."""

    min_mask_fraction: float = 0.05  # of the box area
    fallback: str = "box"


@dataclass(frozen=True)
class PoseConfig:
    """Depth filtering and fitting parameters for 6D pose from mask + depth."""

    min_depth: float = 0.1  # metres; closer readings are sensor artefacts
    max_depth: float = 10.0  # metres
    outlier_mad_k: float = 3.0  # drop points beyond k robust sigmas (1.4826 * MAD) in depth
    min_points: int = 30  # fewer valid points → DEPTH_INVALID
    min_valid_fraction: float = 0.05  # of mask pixels with valid depth
    max_points: int = 20000  # subsample larger masks for PCA (deterministic stride)


@dataclass(frozen=True)
class VerificationConfig:
    """Contrastive verification: the description must beat every alternative by a margin."""

    min_margin: float = 0.1  # probability of the description minus the best alternative's


@dataclass(frozen=True)
class GroundingConfig:
    """Choosing one object when the query says "the" and several remain."""

    ambiguity_margin: float = 0.1  # AMBIGUOUS when the runner-up scores within this of the best


@dataclass(frozen=True)
class FramesConfig:
    """An optional static camera → base transform (tf2 is not on PyPI; this is its stand-in).

    With ``base_frame`` set, poses and grasps are also given in that frame:
    p_base = R · p_camera + t, where (t, R) is the camera optical frame's pose in
    the base frame.
    """

    base_frame: str = ""  # e.g. "base_link"; empty: camera frame only
    camera_translation: tuple[float, ...] = (0.0, 0.0, 0.0)  # metres, in the base frame
    camera_rotation: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)  # quaternion xyzw


@dataclass(frozen=True)
class GraspConfig:
    """A parallel-jaw gripper and how grasps are placed."""

    max_opening: float = 0.085  # metres between the fingers, fully open
    min_opening: float = 0.0  # narrower objects slip through
    clearance: float = 0.01  # metres added to the object's width when opening
    finger_depth: float = 0.03  # how far the fingertips reach past the grasped surface
    pre_grasp_distance: float = 0.10  # metres back along the approach
    max_reach: float = 0.0  # metres from the base origin; 0: not checked
    upright_tolerance_deg: float = 30.0  # major axis this close to vertical: side grasp


@dataclass(frozen=True)
class Config:
    detector: RoleConfig = RoleConfig("fusion")
    segmenter: RoleConfig = RoleConfig("u2netp")
    text_matcher: RoleConfig = RoleConfig("minilm")
    verifier: RoleConfig = RoleConfig("color")
    detection: DetectionConfig = DetectionConfig()
    zoom: ZoomConfig = ZoomConfig()
    segmentation: SegmentationConfig = SegmentationConfig()
    pose: PoseConfig = PoseConfig()
    verification: VerificationConfig = VerificationConfig()
    grounding: GroundingConfig = GroundingConfig()
    frames: FramesConfig = FramesConfig()
    grasp: GraspConfig = GraspConfig()
    model_cache: str | None = None  # default: $XDG_CACHE_HOME/vlaskills/models

    def role(self, name: str) -> RoleConfig:
        value = getattr(self, name)
        assert isinstance(value, RoleConfig)
        return value


def default_config_path() -> Path:
    """The packaged CPU default (``config/default.yaml`` in the repository)."""
    return Path(__file__).resolve().parent.parent / "config" / "default.yaml"


def load_config(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Config:
    """Load ``path`` (default: config/default.yaml) and apply ``key=value`` overrides.

    Override values are parsed as YAML scalars (``0.4``, ``true``, ``[a, b]``).
    """
    source = Path(path) if path is not None else default_config_path()
    data: dict[str, Any] = {}
    if source.exists() or path is not None:
        try:
            loaded = yaml.safe_load(source.read_text())
        except OSError as exc:
            raise ConfigError(f"cannot read config file {source}: {exc.strerror}") from exc
        except yaml.YAMLError as exc:
            raise ConfigError(f"config file {source} is not valid YAML: {exc}") from exc
        if loaded is not None and not isinstance(loaded, dict):
            raise ConfigError(f"config file {source}: expected a mapping at the top level")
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
        raise ConfigError(f"--set {item!r}: expected key=value, e.g. detection.score_threshold=0.4")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {key}: cannot parse value {raw!r}") from exc
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {key}: '{part}' is not a section")
        node = child
    node[parts[-1]] = value


def build(cls: type[T], data: Any, path: str, label: str = "config key") -> T:
    """Fill dataclass ``cls`` from ``data``, checking keys and types.

    ``path`` prefixes the dotted keys in errors; ``label`` names what a key is
    ("config key", or "argument" for skill calls).
    """
    where = path or "config"
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = f"{path}.{unknown[0]}" if path else unknown[0]
        raise ConfigError(f"unknown {label} '{key}'; expected one of: {', '.join(fields)}")
    required = [
        name
        for name, f in fields.items()
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    for name in required:
        if name not in data:
            raise ConfigError(f"missing {label} '{f'{path}.{name}' if path else name}'")
    hints = typing.get_type_hints(cls)
    values = {}
    for name, value in data.items():
        key = f"{path}.{name}" if path else name
        values[name] = _coerce(hints[name], value, key, label)
    try:
        return cls(**values)
    except TypeError as exc:  # a required field is missing
        raise ConfigError(f"{where}: {exc}") from exc
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def _role_config(value: Any, key: str) -> RoleConfig:
    if isinstance(value, str):  # shorthand: `segmenter: grabcut`
        return RoleConfig(value)
    if not isinstance(value, Mapping) or not isinstance(value.get("backend"), str):
        raise ConfigError(f"config key '{key}.backend': expected a backend name")
    params = {}
    for name, section in value.items():
        if name == "backend":
            continue
        if section is None:
            section = {}
        if not isinstance(section, Mapping):
            raise ConfigError(
                f"config key '{key}.{name}': expected the parameters of "
                f"backend '{name}' as a mapping, got {section!r}"
            )
        params[name] = dict(section)
    return RoleConfig(value["backend"], params)


def _coerce(kind: Any, value: Any, key: str, label: str = "config key") -> Any:
    origin = typing.get_origin(kind)
    args = typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for option in (a for a in args if a is not type(None)):
            try:
                return _coerce(option, value, key, label)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0])
    if kind is RoleConfig:
        return _role_config(value, key)
    if dataclasses.is_dataclass(kind):
        return build(kind, value, key, label)  # type: ignore[arg-type]
    if kind is typing.Any:
        return value
    if origin in (Mapping, dict) or kind is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{label} '{key}': expected a mapping, got {value!r}")
        return dict(value)
    if origin is tuple:
        if isinstance(value, str) or not isinstance(value, (list, tuple)):
            value = [value]
        item = args[0] if args else typing.Any
        return tuple(_coerce(item, v, f"{key}[{i}]", label) for i, v in enumerate(value))
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{label} '{key}': expected true or false, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{label} '{key}': expected a number, got {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{label} '{key}': expected an integer, got {value!r}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{label} '{key}': expected a string, got {value!r}")
        return value
    raise ConfigError(f"{label} '{key}': unsupported type {kind!r}")  # pragma: no cover
