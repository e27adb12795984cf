"""The skills as one table: typed arguments, one run function, one JSON shape.

Every face of vlaskills reads this table — the CLI, the py_trees leaves, the
ROS 2 actions and the MCP tools — so a skill is implemented once. ``args`` is a
frozen dataclass whose fields (with a ``help`` in their metadata) are the
skill's parameters; :func:`args_schema` derives the JSON schema from it, and a
tree spec's leaf keys are the same fields. A run given an :class:`ObjectContext`
(a tree's later leaves) verifies, localizes or grasps that object instead of
finding its query again.

    find_object ─┬─ plain noun: detect → locate the target (pose or pose_failure)
                 └─ more than a noun: grounding (as ground_query)
    localize_pose = find_object (or the given object) → localize_pose
    propose_grasp = localize_pose → grasp (camera frame, and base frame when set)
    verify_object = box | given object | find_object(noun) → verify_object
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..config import GraspConfig, build, field_rule
from ..failures import ConfigError, FailureCode, InputError, SkillFailure
from ..hints import Hint
from ..runtime import Perception
from ..timing import RunContext
from ..types import Frame
from ._pipeline import BOX_LABEL, ObjectContext, given_object, object_in_box
from .find_object import find_object
from .ground_query import ground_query
from .localize_pose import Localization, base_transform, localize_pose
from .propose_grasp import Grasp, grasp_scene, propose_grasp
from .results import FindResult, FoundObject
from .verify_object import Verification, read_description, verify_object

__all__ = [
    "BOX_LABEL",
    "SKILLS",
    "GraspArgs",
    "GraspPlan",
    "ObjectContext",
    "QueryArgs",
    "SkillSpec",
    "VerifiedObject",
    "VerifyArgs",
    "args_schema",
    "object_in_box",
    "run_skill",
]


def _help(text: str) -> dict[str, str]:
    return {"help": text}


@dataclass(frozen=True)
class QueryArgs:
    query: str = field(metadata=_help("the object: 'mug', 'the red cup on the left'"))


@dataclass(frozen=True)
class VerifyArgs:
    description: str = field(metadata=_help("what the object should be: 'red cup'"))
    query: str = field(default="", metadata=_help("the object to check; default: its noun"))
    box: tuple[float, ...] = field(default=(), metadata=_help("or its box [x1, y1, x2, y2] px"))


@dataclass(frozen=True)
class GraspArgs:
    query: str = field(metadata=_help("the object to grasp"))
    max_opening: float = field(default=0.0, metadata=_help("gripper opening in m; 0: config"))


@dataclass(frozen=True)
class VerifiedObject:
    target: FoundObject
    verification: Verification


@dataclass(frozen=True)
class GraspPlan:
    localization: Localization
    grasp: Grasp
    grasp_in_base: Grasp | None = None


Outcome = FindResult | Localization | VerifiedObject | GraspPlan | SkillFailure


@dataclass(frozen=True)
class SkillSpec:
    name: str
    summary: str  # one line for tool lists: what it answers
    args: type
    # (perception, frame, typed args, context); an ObjectContext (``_pipeline``) hands
    # verify / localize / grasp the object an earlier step found instead of its query
    run: Callable[[Perception, Frame, Any, RunContext], Outcome]
    needs_depth: bool = False


def _find(perception: Perception, frame: Frame, args: QueryArgs, context: RunContext) -> Outcome:
    return find_object(perception, frame, args.query, context=context)


def _ground(perception: Perception, frame: Frame, args: QueryArgs, context: RunContext) -> Outcome:
    return ground_query(perception, frame, args.query, context=context)


def _localize(
    perception: Perception, frame: Frame, args: QueryArgs, context: RunContext
) -> Outcome:
    if frame.depth is None:
        return SkillFailure(
            FailureCode.NO_DEPTH,
            "localizing needs a depth image",
            hints=(Hint.fix_input("pass a depth image registered to the colour image", "depth"),),
        )
    if frame.intrinsics is None:
        return SkillFailure(
            FailureCode.NO_CAMERA_INFO,
            "localizing needs camera intrinsics",
            hints=(Hint.fix_input("pass the camera's fx, fy, cx, cy", "intrinsics"),),
        )
    target, seen = given_object(context), None
    if target is None:
        found = find_object(perception, frame, args.query, context=context)
        if isinstance(found, SkillFailure):
            return found
        target, seen = found.target, found.seen
    with context.stage("pose"):
        return localize_pose(perception, frame, target, seen)


def _verify(perception: Perception, frame: Frame, args: VerifyArgs, context: RunContext) -> Outcome:
    """The object comes from ``box``, else from the run's given object, else from finding
    ``query`` (default: the noun alone, so that "red cup" finds any cup and then checks
    that it is red)."""
    description = read_description(args.description)  # before any model runs
    target = given_object(context)
    if args.box:
        target = object_in_box(perception, frame, args.box, args.query or description.text)
    elif target is None:
        query = args.query or description.noun
        found = find_object(perception, frame, query, with_pose=False, context=context)
        if isinstance(found, SkillFailure):
            return found
        target = found.target
    with context.stage("verify"):
        verdict = verify_object(perception, frame, target, description)
    return verdict if isinstance(verdict, SkillFailure) else VerifiedObject(target, verdict)


def _grasp(perception: Perception, frame: Frame, args: GraspArgs, context: RunContext) -> Outcome:
    located = _localize(perception, frame, QueryArgs(args.query), context)
    if not isinstance(located, Localization):
        return located
    config = perception.config.grasp
    if args.max_opening > 0:
        try:  # the config's declared range, and min_opening <= max_opening
            config = dataclasses.replace(config, max_opening=args.max_opening)
        except ValueError as exc:
            raise InputError(f"propose_grasp: max_opening: {exc}") from None
    base = base_transform(perception, frame)  # known: located's pose_in_base used it
    if isinstance(base, SkillFailure):
        return base
    with context.stage("grasp"):
        grasp = propose_grasp(located.pose, config, base, grasp_scene(frame, located, config, base))
    if isinstance(grasp, SkillFailure):
        return SkillFailure(
            grasp.code,
            grasp.message,
            {**grasp.evidence, "target": located.target.evidence()},
            grasp.hints,
        )
    in_base = None
    if base is not None:
        in_base = dataclasses.replace(
            grasp,
            pose=base.pose(grasp.pose),
            pre_grasp=base.pose(grasp.pre_grasp),
            approach=tuple(float(v) for v in base.vector(grasp.approach)),  # type: ignore[arg-type]
        )
    return GraspPlan(located, grasp, in_base)


SKILLS: dict[str, SkillSpec] = {
    spec.name: spec
    for spec in (
        SkillSpec(
            "find_object", "Find an object by description; pose with depth.", QueryArgs, _find
        ),
        SkillSpec(
            "ground_query",
            "Resolve attributes and spatial relations to one object.",
            QueryArgs,
            _ground,
        ),
        SkillSpec(
            "localize_pose",
            "6D pose of an object from depth.",
            QueryArgs,
            _localize,
            needs_depth=True,
        ),
        SkillSpec(
            "verify_object",
            "Check an object against a description, contrastively.",
            VerifyArgs,
            _verify,
        ),
        SkillSpec(
            "propose_grasp",
            "Parallel-gripper grasp and pre-grasp for an object.",
            GraspArgs,
            _grasp,
            needs_depth=True,
        ),
    )
}


def parse_args(spec: SkillSpec, args: Mapping[str, Any]) -> Any:
    """Typed arguments, or InputError naming the bad argument."""
    if not isinstance(args, Mapping):
        raise InputError(
            f"{spec.name}: args: expected a mapping of argument names to values "
            f"(e.g. {{'query': 'mug'}}), got {_kind(args)}"
        )
    try:
        parsed: Any = build(spec.args, dict(args), "", label="argument")
    except ConfigError as exc:
        raise InputError(f"{spec.name}: {exc.message}") from exc
    opening = getattr(parsed, "max_opening", 0.0)
    if opening != 0.0:  # 0 takes the config's; else the grasp config's declared range
        rule = field_rule(GraspConfig, "max_opening")
        try:
            GraspConfig(max_opening=opening)
        except ValueError:
            raise InputError(
                f"{spec.name}: argument 'max_opening': expected 0 (the config's) or {rule}, "
                f"got {opening!r}"
            ) from None
    return parsed


def _kind(value: object) -> str:
    """A value's type for an "expected X, got Y" message (never the value: it may be huge)."""
    return "None" if value is None else type(value).__name__


def run_skill(
    name: str,
    perception: Perception,
    frame: Frame,
    args: Mapping[str, Any],
    context: RunContext | None = None,
) -> Outcome:
    """Run skill ``name``; misuse raises InputError, misses return SkillFailure.

    Misuse: an unknown skill; ``perception`` not a :class:`~vlaskills.runtime.Perception`;
    ``frame`` not a :class:`~vlaskills.types.Frame`; ``args`` not a mapping, or an
    argument unknown, mistyped or out of range; ``context`` not a RunContext. Each error
    says what was expected and what came ("expected X, got Y").
    """
    if not isinstance(name, str) or name not in SKILLS:
        shown = repr(name[:80]) if isinstance(name, str) else _kind(name)
        raise InputError(f"unknown skill {shown}; known: {', '.join(SKILLS)}")
    if not isinstance(perception, Perception):
        raise InputError(
            f"{name}: perception: expected a vlaskills.runtime.Perception, got {_kind(perception)}"
        )
    if not isinstance(frame, Frame):
        raise InputError(
            f"{name}: frame: expected a vlaskills.types.Frame (Frame(rgb=HxWx3 uint8 array)), "
            f"got {_kind(frame)}"
        )
    if context is not None and not isinstance(context, RunContext):
        raise InputError(
            f"{name}: context: expected a vlaskills.timing.RunContext or None, got {_kind(context)}"
        )
    spec = SKILLS[name]
    return spec.run(perception, frame, parse_args(spec, args), context or RunContext())


_JSON_TYPES = {str: "string", float: "number", int: "integer", bool: "boolean"}


def args_schema(args: type) -> dict[str, Any]:
    """The JSON schema of an args dataclass (types, defaults, descriptions, required)."""
    hints = typing.get_type_hints(args)
    properties: dict[str, Any] = {}
    required = []
    for f in dataclasses.fields(args):
        kind = hints[f.name]
        if typing.get_origin(kind) is tuple:
            item = typing.get_args(kind)[0]
            prop: dict[str, Any] = {"type": "array", "items": {"type": _JSON_TYPES[item]}}
        else:
            prop = {"type": _JSON_TYPES[kind]}
        if "help" in f.metadata:
            prop["description"] = f.metadata["help"]
        if f.default is dataclasses.MISSING:
            required.append(f.name)
        else:
            prop["default"] = list(f.default) if isinstance(f.default, tuple) else f.default
        properties[f.name] = prop
    return {
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": False,
    }
