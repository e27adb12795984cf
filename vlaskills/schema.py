"""Typed sections from mappings: the one mechanism behind the config and every backend's params.

:func:`build` fills a frozen dataclass from a mapping (a YAML section, ``--set``
overrides, a skill call's arguments), rejecting unknown keys and wrongly typed
values with an error that names the dotted key. A section field declares its valid
range (:func:`ranged`) or its choices (:func:`one_of`) once, in its metadata, and a
section that mixes in :class:`Checked` enforces them on construction. A field's
``help`` and ``unit`` (keywords of :func:`ranged`, :func:`one_of` and :func:`doc`)
are the one source of the parameter documentation: config/default.yaml's comments,
``vlaskills config`` and the ROS parameter descriptors are generated from them.

This module imports nothing of vlaskills but its failures, so the plugin registry
can use it while :mod:`vlaskills.config` looks registered names up in the registry.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from .failures import ConfigError

__all__ = [
    "Bounds",
    "Checked",
    "FieldValueError",
    "RoleConfig",
    "build",
    "check_fields",
    "doc",
    "field_help",
    "field_rule",
    "one_of",
    "ranged",
    "short",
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


def _doc(help: str, unit: str) -> dict[str, str]:
    return {k: v for k, v in (("help", help), ("unit", unit)) if v}


def ranged(
    default: float,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    help: str = "",
    unit: str = "",
) -> Any:
    """A numeric section field with its valid range (finite, within lo..hi), what it
    means (``help``) and its unit (``unit``, e.g. "m", "ms", "px")."""
    bounds = Bounds(lo, hi, lo_open, hi_open)
    return field(default=default, metadata={"range": bounds, **_doc(help, unit)})


def one_of(default: str, names: Callable[[], Iterable[str]], *, help: str = "") -> Any:
    """A string section field whose value must be ``default`` or one of ``names()``.

    ``names`` is looked up only for another value (the default needs no lookup, so
    the defaults can be built while the modules ``names`` reads are still importing).
    """
    return field(default=default, metadata={"choices": names, **_doc(help, "")})


def doc(default: Any = dataclasses.MISSING, *, help: str, unit: str = "", **kwargs: Any) -> Any:
    """A field with no declared range, documented: ``help`` (what it means) and ``unit``.

    ``kwargs`` go to :func:`dataclasses.field` (e.g. ``default_factory``).
    """
    return field(default=default, metadata=_doc(help, unit), **kwargs)


def field_help(cls: type, name: str) -> str:
    """Field ``name`` of ``cls`` documented in words: its help and unit ("" when it has
    neither), e.g. "farther objects are OUT_OF_RANGE (m)"."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    text, unit = f.metadata.get("help", ""), f.metadata.get("unit", "")
    if text and unit:
        return f"{text} ({unit})"
    return str(text or unit)


def field_rule(cls: type, name: str) -> str:
    """What field ``name`` of section ``cls`` accepts, in words ("" when it declares nothing)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if "range" in f.metadata:
        integer = typing.get_type_hints(cls)[name] is int
        return str(f.metadata["range"].describe(integer))
    if "choices" in f.metadata:
        return "one of: " + ", ".join(f.metadata["choices"]())
    return ""


def check_fields(section: Any) -> None:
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
                    f.name, f"expected one of: {', '.join(names)}; got {short(value)}"
                )


def short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


class Checked:
    """Mixin: a section dataclass that enforces its fields' declared ranges on construction."""

    def __post_init__(self) -> None:
        check_fields(self)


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
