"""Typed configuration, loaded from ``config/*.yaml`` plus ``--set key=value`` overrides.

One mechanism builds every section and every backend's parameters: a frozen
dataclass is filled from a mapping by :func:`build`, which rejects unknown
keys and wrongly typed values with an error that names the dotted key.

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
import types
import typing
from collections.abc import Callable, Iterable, Mapping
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
    "field_rule",
    "load_config",
    "override_config",
]

T = TypeVar("T")


class FieldValueError(ValueError):
    """A section field's value is outside its declared range; ``build`` names the dotted key."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(f"{name}: {reason}")
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class Bounds:
    """A number's valid range; always finite (NaN and infinities are refused)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False  # lo itself is outside the range
    hi_open: bool = False

    def holds(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo):
            return False
        return self.hi is None or (value < self.hi if self.hi_open else value <= self.hi)

    def describe(self, integer: bool) -> str:
        kind = "an integer" if integer else "a number"
        if self.lo is not None and self.hi is not None:
            left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
            return f"{kind} in {left}{_num(self.lo)}, {_num(self.hi)}{right}"
        if self.lo is not None:
            return f"{kind} {'>' if self.lo_open else '>='} {_num(self.lo)}"
        if self.hi is not None:
            return f"{kind} {'<' if self.hi_open else '<='} {_num(self.hi)}"
        return f"a finite {kind[2:] if integer else 'number'}"


def _num(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


def ranged(
    default: float,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> Any:
    """A numeric section field with its valid range (finite, within lo..hi)."""
    return field(default=default, metadata={"range": Bounds(lo, hi, lo_open, hi_open)})


def one_of(default: str, names: Callable[[], Iterable[str]]) -> Any:
    """A string section field whose value must be ``default`` or one of ``names()``.

    ``names`` is looked up only for another value (the default needs no lookup, so
    the defaults can be built while the modules ``names`` reads are still importing).
    """
    return field(default=default, metadata={"choices": names})


def field_rule(cls: type, name: str) -> str:
    """What field ``name`` of section ``cls`` accepts, in words ("" when it declares nothing)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if "range" in f.metadata:
        integer = typing.get_type_hints(cls)[name] is int
        return str(f.metadata["range"].describe(integer))
    if "choices" in f.metadata:
        return "one of: " + ", ".join(f.metadata["choices"]())
    return ""


def _check_fields(section: Any) -> None:
    """Enforce every field's declared range or choices (called by each section's __post_init__)."""
    for f in dataclasses.fields(section):
        value = getattr(section, f.name)
        if "range" in f.metadata:
            bounds: Bounds = f.metadata["range"]
            integer = isinstance(f.default, int) and not isinstance(f.default, bool)
            ok = (
                isinstance(value, (int, float))
                and not isinstance(value, bool)
                and (isinstance(value, int) or not integer)
                and bounds.holds(float(value))
            )
            if not ok:
                raise FieldValueError(f.name, f"expected {bounds.describe(integer)}, got {value!r}")
        if "choices" in f.metadata and value != f.default:
            names = tuple(f.metadata["choices"]())
            if value not in names:
                raise FieldValueError(
                    f.name, f"expected one of: {', '.join(names)}; got {_short(value)}"
                )


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


class _Checked:
    """Mixin: a section dataclass that enforces its fields' declared ranges on construction."""

    def __post_init__(self) -> None:
        _check_fields(self)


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
class DetectionConfig(_Checked):
    """Thresholds applied by the core to every detector's candidates."""

    score_threshold: float = ranged(0.3, 0.0, 1.0)  # calibrated; below it: not found
    evidence_threshold: float = ranged(0.15, 0.0, 1.0)  # weaker ones still "seen" evidence
    nms_iou: float = ranged(0.45, 0.0, 1.0, lo_open=True)  # class-aware NMS overlap
    max_detections: int = ranged(20, 1, 10_000)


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
class SegmentationConfig(_Checked):
    """When to distrust a mask and fall back to another segmenter (the plain box by default)."""

    min_mask_fraction: float = ranged(0.05, 0.0, 1.0)  # of the box area
    fallback: str = one_of("box", _segmenter_names)  # a registered segmenter


@dataclass(frozen=True)
class PoseConfig(_Checked):
    """Depth filtering and fitting parameters for 6D pose from mask + depth."""

    min_depth: float = ranged(0.1, 0.0, 1000.0)  # metres; closer readings are sensor artefacts
    max_depth: float = ranged(10.0, 0.0, 1000.0, lo_open=True)  # metres
    # drop points beyond k robust sigmas (1.4826 * MAD) in depth
    outlier_mad_k: float = ranged(3.0, 0.0, 1000.0, lo_open=True)
    min_points: int = ranged(30, 1, 10_000_000)  # fewer valid points → DEPTH_INVALID
    min_valid_fraction: float = ranged(0.05, 0.0, 1.0)  # of mask pixels with valid depth
    # subsample larger masks for PCA (deterministic stride)
    max_points: int = ranged(20000, 1, 10_000_000)

    def __post_init__(self) -> None:
        _check_fields(self)
        if not self.min_depth < self.max_depth:
            raise FieldValueError(
                "max_depth",
                f"expected more than min_depth ({self.min_depth:g} m), got {self.max_depth:g}",
            )


@dataclass(frozen=True)
class VerificationConfig(_Checked):
    """Contrastive verification: the description must beat every alternative by a margin."""

    # probability of the description minus the best alternative's
    min_margin: float = ranged(0.1, 0.0, 1.0)


@dataclass(frozen=True)
class GroundingConfig(_Checked):
    """Choosing one object when the query says "the" and several remain."""

    # AMBIGUOUS when the runner-up scores within this of the best
    ambiguity_margin: float = ranged(0.1, 0.0, 1.0)


# a rotation this close to unit length is normalised (values rounded in a YAML file);
# farther, it is a mistake, not a rotation
QUATERNION_NORM_TOLERANCE = 1e-2


@dataclass(frozen=True)
class FramesConfig:
    """An optional static camera → base transform (tf2 is not on PyPI; this is its stand-in).

    With ``base_frame`` set, poses and grasps are also given in that frame:
    p_base = R · p_camera + t, where (t, R) is the camera optical frame's pose in
    the base frame. ``camera_translation``: 3 finite numbers (metres);
    ``camera_rotation``: a unit quaternion xyzw (4 finite numbers, normalised when
    its length is within 1 % of 1).
    """

    base_frame: str = ""  # e.g. "base_link"; empty: camera frame only
    camera_translation: tuple[float, ...] = (0.0, 0.0, 0.0)  # metres, in the base frame
    camera_rotation: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)  # quaternion xyzw

    def __post_init__(self) -> None:
        t, q = self.camera_translation, self.camera_rotation
        if len(t) != 3 or not all(_finite(v) for v in t):
            raise FieldValueError(
                "camera_translation", f"expected [x, y, z], 3 finite metres, got {_short(t)}"
            )
        if len(q) != 4 or not all(_finite(v) for v in q):
            raise FieldValueError(
                "camera_rotation",
                f"expected a unit quaternion [qx, qy, qz, qw], 4 finite numbers, got {_short(q)}",
            )
        norm = math.sqrt(sum(float(v) ** 2 for v in q))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise FieldValueError(
                "camera_rotation",
                f"expected a unit quaternion [qx, qy, qz, qw] (length 1), got {_short(q)} "
                f"of length {norm:.6g}",
            )
        object.__setattr__(self, "camera_rotation", tuple(float(v) / norm for v in q))
        object.__setattr__(self, "camera_translation", tuple(float(v) for v in t))


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# no parallel gripper opens or reaches farther than this (metres)
MAX_GRIPPER_METRES = 10.0


@dataclass(frozen=True)
class GraspConfig(_Checked):
    """A parallel-jaw gripper and how grasps are placed."""

    # metres between the fingers, fully open
    max_opening: float = ranged(0.085, 0.0, MAX_GRIPPER_METRES, lo_open=True)
    min_opening: float = ranged(0.0, 0.0, MAX_GRIPPER_METRES)  # narrower objects slip through
    # metres added to the object's width when opening
    clearance: float = ranged(0.01, 0.0, MAX_GRIPPER_METRES)
    # how far the fingertips reach past the grasped surface
    finger_depth: float = ranged(0.03, 0.0, MAX_GRIPPER_METRES)
    # metres back along the approach
    pre_grasp_distance: float = ranged(0.10, 0.0, MAX_GRIPPER_METRES)
    max_reach: float = ranged(0.0, 0.0, 1000.0)  # metres from the base origin; 0: not checked
    # major axis this close to vertical: side grasp
    upright_tolerance_deg: float = ranged(30.0, 0.0, 90.0)

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.min_opening > self.max_opening:
            raise FieldValueError(
                "min_opening",
                f"expected at most max_opening ({self.max_opening:g} m), got {self.min_opening:g}",
            )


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
            f"--set {_short(item)}: expected key=value, e.g. detection.score_threshold=0.4"
        )
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an integer of > 4300 digits
        raise ConfigError(f"--set {_short(key)}: cannot parse value {_short(raw)}") from exc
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
    except FieldValueError as exc:
        key = f"{path}.{exc.name}" if path else exc.name
        raise ConfigError(f"{label} '{key}': {exc.reason}") from exc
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
