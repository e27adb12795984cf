"""Behaviour trees from YAML specs (``config/trees/*.yaml``).

A spec names a root node; a node is a one-key mapping ``{type: body}``::

    name: grasp_object
    description: find, verify, localize, then grasp
    root:
      sequence:
        name: grasp
        children:
          - find_object: {query: "", overrides: ["detection.score_threshold=0.3"]}
          - verify_object: {}
          - localize_pose: {}
          - propose_grasp: {max_opening: 0.085}

Composites: ``sequence`` and ``selector`` (fallback), with ``name``,
``children`` and ``memory`` (default true). Leaves: ``find_object``,
``ground_query``, ``verify_object``, ``localize_pose``, ``propose_grasp`` —
the skill table's names — each with an optional ``name`` and ``overrides``
(config ``key=value`` for that leaf only, from the per-call list of
:mod:`vlaskills.overrides`: thresholds and role backends, never model paths or
frames) plus the skill's own arguments (the fields of its args dataclass in
:mod:`vlaskills.skills.registry`, all optional here). An empty ``query`` reads
the blackboard's; verify's ``description`` defaults to what the query says.
Every error names the file and the key path.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import py_trees
import yaml

from ..config import Config, override_config
from ..failures import ConfigError
from ..overrides import check_call_overrides
from ..skills.registry import SKILLS
from .behaviours import (
    FindObject,
    GroundQuery,
    LocalizePose,
    ProposeGrasp,
    SkillBehaviour,
    VerifyObject,
)

__all__ = ["TreeSpec", "build_tree", "leaf_fields", "load_spec"]

_LEAVES: dict[str, type[SkillBehaviour]] = {
    leaf.skill: leaf for leaf in (FindObject, GroundQuery, VerifyObject, LocalizePose, ProposeGrasp)
}
_COMPOSITES = {"sequence": py_trees.composites.Sequence, "selector": py_trees.composites.Selector}


@dataclass(frozen=True)
class TreeSpec:
    name: str
    description: str
    root: Mapping[str, Any]
    source: str  # the file it came from, for error messages


def load_spec(path: str | Path) -> TreeSpec:
    source = str(path)
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read tree spec: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping with 'name' and 'root'")
    unknown = sorted(set(data) - {"name", "description", "root"})
    if unknown:
        raise ConfigError(f"{source}: unknown key '{unknown[0]}'; expected name, description, root")
    if "root" not in data:
        raise ConfigError(f"{source}: missing key 'root'")
    spec = TreeSpec(
        str(data.get("name", Path(path).stem)),
        str(data.get("description", "")),
        data["root"],
        source,
    )
    build_tree(spec, "check")  # validate the whole tree now, not at the first tick
    return spec


def build_tree(spec: TreeSpec, namespace: str) -> py_trees.behaviour.Behaviour:
    """A fresh behaviour tree for ``spec`` whose leaves share blackboard ``namespace``."""
    return _node(spec.root, "root", spec.source, namespace)


def _node(node: Any, where: str, source: str, namespace: str) -> py_trees.behaviour.Behaviour:
    if not isinstance(node, Mapping) or len(node) != 1:
        raise ConfigError(
            f"{source}: {where}: expected one node type, e.g. "
            f"{{sequence: ...}} or {{find_object: ...}}"
        )
    kind, body = next(iter(node.items()))
    body = {} if body is None else body
    if not isinstance(body, Mapping):
        raise ConfigError(f"{source}: {where}.{kind}: expected a mapping")
    if kind in _COMPOSITES:
        _check_keys(body, {"name", "children", "memory"}, f"{where}.{kind}", source)
        children = body.get("children")
        if not isinstance(children, list) or not children:
            raise ConfigError(f"{source}: {where}.{kind}.children: expected a list of nodes")
        built = [
            _node(c, f"{where}.{kind}.children[{i}]", source, namespace)
            for i, c in enumerate(children)
        ]
        return _COMPOSITES[kind](
            str(body.get("name", kind)), memory=bool(body.get("memory", True)), children=built
        )
    if kind not in _LEAVES:
        known = ", ".join([*_COMPOSITES, *_LEAVES])
        raise ConfigError(f"{source}: {where}: unknown node type '{kind}'; known: {known}")
    fields = leaf_fields(kind)
    _check_keys(body, {"name", "overrides", *fields}, f"{where}.{kind}", source)
    kwargs = {
        key: _field_value(body[key], kind_of, help_text, f"{source}: {where}.{kind}.{key}")
        for key, (kind_of, help_text) in fields.items()
        if key in body
    }
    overrides = body.get("overrides", [])
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        raise ConfigError(f"{source}: {where}.{kind}.overrides: expected a list of key=value")
    try:
        check_call_overrides(overrides)  # the per-call list, as MCP `set` and ROS goals
        override_config(Config(), overrides)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {where}.{kind}.overrides: {exc.message}") from exc
    return _LEAVES[kind](str(body.get("name", kind)), namespace, overrides=overrides, **kwargs)


def leaf_fields(kind: str) -> dict[str, tuple[Any, str]]:
    """A leaf's own keys: its skill's argument fields, ``{name: (type, help)}``."""
    args = SKILLS[kind].args
    hints = typing.get_type_hints(args)
    return {f.name: (hints[f.name], f.metadata.get("help", "")) for f in dataclasses.fields(args)}


def _field_value(value: Any, kind_of: Any, help_text: str, where: str) -> Any:
    """``value`` as the argument's type (an int for a float, a list for a tuple), or a
    ConfigError saying what was expected."""
    about = f" ({help_text})" if help_text else ""
    if typing.get_origin(kind_of) is tuple:
        item = typing.get_args(kind_of)[0]
        if isinstance(value, list) and all(_is(v, item) for v in value):
            return tuple(item(v) for v in value)
        raise ConfigError(f"{where}: expected a list of {item.__name__}{about}, got {value!r}")
    if not _is(value, kind_of):
        raise ConfigError(f"{where}: expected a {kind_of.__name__}{about}, got {value!r}")
    return kind_of(value)


def _is(value: Any, kind_of: type) -> bool:
    if isinstance(value, bool) and kind_of is not bool:
        return False
    if kind_of is float:
        return isinstance(value, int | float)
    return isinstance(value, kind_of)


def _check_keys(body: Mapping[str, Any], allowed: set[str], where: str, source: str) -> None:
    unknown = sorted(set(body) - allowed)
    if unknown:
        raise ConfigError(
            f"{source}: {where}.{unknown[0]}: unknown key; "
            f"expected one of {', '.join(sorted(allowed))}"
        )
