"""The MCP tool table, generated from the skill table (one source of truth).

Each skill in :data:`vlaskills.skills.registry.SKILLS` becomes a tool whose
input schema is ``args_schema(spec.args)`` plus the frame-source arguments
(where the image comes from: files when the server reads them, ``camera`` when
it has cameras, ``fresh_frame`` when one is live) and ``set`` (config overrides,
as the failure hints suggest them). ``capabilities`` and, when the behaviour-tree
runner is installed, ``run_tree`` join them. Descriptions are written for an LLM
planner (:mod:`.descriptions`) and every tool has an output schema
(:mod:`.outputs`); the whole listing stays within :data:`LISTING_TOKEN_BUDGET`
(:func:`token_estimate`: characters / 4). A call's arguments are checked against
the very schema the planner was given; what does not fit is a
:class:`~vlaskills.failures.UsageError` (an MCP error at the boundary), never a
half-run skill.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from ..failures import ConfigError, InputError, UsageError
from ..hints import Hint
from ..io import check_box_values
from ..overrides import PER_CALL_PREFIXES, PER_CALL_ROLES, check_call_override
from ..skills.find_object import MAX_QUERY_CHARS
from ..skills.registry import SKILLS, args_schema
from .descriptions import tool_texts
from .outputs import output_schema

__all__ = [
    "FRAME_ARGUMENTS",
    "LISTING_TOKEN_BUDGET",
    "MAX_PATH_CHARS",
    "SETTABLE_PREFIXES",
    "ArgumentError",
    "ToolDef",
    "build_tools",
    "token_estimate",
]

MAX_PATH_CHARS = 4096
MAX_OVERRIDES = 8
MAX_LIST_ITEMS = 64  # no tool argument is a longer list (a box has 4, intrinsics 4)
# what a planner may change per call: the one list every face uses (vlaskills.overrides)
SETTABLE_PREFIXES = PER_CALL_PREFIXES
SETTABLE_ROLES = PER_CALL_ROLES

FRAME_ARGUMENTS = ("image", "depth", "depth_scale", "intrinsics", "camera", "fresh_frame")
# what the whole tools/list may cost a planner's context, by token_estimate (chars / 4)
LISTING_TOKEN_BUDGET = 2000
_TEXT_ARGUMENTS = ("query", "description")  # checked like a query (length, not blank)


@dataclass(frozen=True)
class ToolDef:
    """One MCP tool: its name, description, JSON input schema and output schema.

    ``skill`` names the SKILLS entry it runs (None for capabilities/run_tree);
    ``frame`` says whether it takes the frame-source arguments.
    """

    name: str
    description: str
    input_schema: dict[str, Any]
    skill: str | None = None
    frame: bool = False
    output_schema: dict[str, Any] | None = None

    @cached_property
    def validator(self) -> Any:
        """The compiled JSON-schema validator (built once per tool)."""
        from jsonschema import Draft202012Validator

        return Draft202012Validator(self.input_schema)

    def listing(self) -> dict[str, Any]:
        """What ``tools/list`` shows a planner (and what its token estimate counts)."""
        listed = {
            "name": self.name,
            "description": self.description,
            "inputSchema": self.input_schema,
            "annotations": {"readOnlyHint": True},  # perception never moves the robot
        }
        if self.output_schema is not None:
            listed["outputSchema"] = self.output_schema
        return listed


# a call that does not fit its schema (the message names the argument): the one
# UsageError class of vlaskills.failures, under the name older callers use
ArgumentError = UsageError


def _frame_properties(
    cameras: Sequence[str], depth: bool, files: bool, live: bool
) -> dict[str, Any]:
    props: dict[str, Any] = {"image": {"type": "string"}}
    if depth and files:
        props["depth"] = {"type": "string", "description": "PNG mm or .npy m"}
        props["depth_scale"] = {"type": "number", "default": 0.001}
        props["intrinsics"] = {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 4,
            "maxItems": 4,
            "description": "fx,fy,cx,cy px",
        }
    if cameras:
        props["camera"] = {"type": "string", "enum": list(cameras)}
        if len(cameras) > 1:
            props["camera"]["description"] = f"default: {cameras[0]}"
    if live:
        props["fresh_frame"] = {
            "type": "boolean",
            "description": "newer than the call (default: recent)",
        }
    return props


_SET_PROPERTY = {
    "type": "array",
    "items": {"type": "string"},
    "maxItems": MAX_OVERRIDES,
    "description": "key=value",
}


def _with_frame(
    schema: dict[str, Any], cameras: Sequence[str], depth: bool, files: bool, live: bool
) -> dict[str, Any]:
    out = copy.deepcopy(schema)
    out["properties"] = {
        **out["properties"],
        **_frame_properties(cameras, depth, files, live),
        "set": _SET_PROPERTY,
    }
    return out


def build_tools(
    cameras: Sequence[str] = (),
    trees: Sequence[str] | None = None,
    *,
    files: bool = True,
    live: bool = False,
    labels: Sequence[str] | None = (),
    base_frame: str = "",
) -> dict[str, ToolDef]:
    """Every tool this server offers, by name, in listing order.

    ``cameras`` are the named frame sources (their names become the ``camera``
    enum, the first the default); ``trees`` the runnable tree names (None: no tree
    runner, no run_tree); ``files``: calls may name image files (else only ``image``
    is listed, to say so when named); ``live``: a camera waits for new frames
    (``fresh_frame``); ``labels`` the detector's vocabulary (None: open; empty: not
    known) and ``base_frame`` the frame poses are also given in, for the descriptions.
    """
    texts = tool_texts(labels, base_frame)
    tools: dict[str, ToolDef] = {}
    for name, spec in SKILLS.items():
        depth = name != "verify_object"  # verifying works on colour alone
        schema = _with_frame(args_schema(spec.args), cameras, depth, files, live)
        tools[name] = ToolDef(
            name, texts[name], schema, skill=name, frame=True, output_schema=output_schema(name)
        )
    if trees is not None:
        tree_schema = {
            "type": "object",
            "properties": {
                "tree": {"type": "string", "enum": list(trees)},
                "query": {"type": "string", "description": "the object"},
            },
            "required": ["tree"],
            "additionalProperties": False,
        }
        tools["run_tree"] = ToolDef(
            "run_tree",
            texts["run_tree"],
            _with_frame(tree_schema, cameras, True, files, live),
            frame=True,
            output_schema=output_schema("run_tree"),
        )
    tools["capabilities"] = ToolDef(
        "capabilities",
        texts["capabilities"],
        {"type": "object", "properties": {}, "additionalProperties": False},
        output_schema=output_schema("capabilities"),
    )
    return tools


def check_arguments(tool: ToolDef, arguments: Mapping[str, Any] | None) -> dict[str, Any]:
    """``arguments`` validated against ``tool``'s schema, or UsageError naming the problem.

    Messages never echo a long value back (a megabyte string stays out of logs
    and planner context).
    """
    args = dict(arguments or {})
    for key, value in args.items():
        if isinstance(value, str):
            limit = MAX_QUERY_CHARS if key in _TEXT_ARGUMENTS else MAX_PATH_CHARS
            if len(value) > limit:
                raise UsageError(
                    f"argument '{key}' has {len(value)} characters; at most {limit} are accepted",
                    hints=(Hint.fix_input("describe the object in a few words", key),)
                    if key in _TEXT_ARGUMENTS
                    else (),
                )
        elif isinstance(value, (list, dict)) and len(value) > MAX_LIST_ITEMS:
            raise UsageError(
                f"argument '{_short(str(key))}' has {len(value)} items; "
                f"at most {MAX_LIST_ITEMS} are accepted"
            )
    errors = sorted(tool.validator.iter_errors(args), key=lambda e: [str(p) for p in e.path])
    if errors:
        raise UsageError(f"{tool.name}: {_describe(errors[0], tool)}")
    for key in _TEXT_ARGUMENTS:
        if key in tool.input_schema.get("required", ()) and not str(args[key]).strip():
            raise UsageError(f"argument '{key}' is empty; say what to look for")
    for item in args.get("set", []):
        check_override(item)
    if args.get("box"):  # 1e300 or 10**400 is no box on a camera image
        try:
            check_box_values(args["box"], "argument 'box'")
        except InputError as exc:
            raise UsageError(exc.message, exc.hints) from None
    return args


def check_override(item: str) -> None:
    """Only the per-call keys of vlaskills.overrides may be set (thresholds, role backends)."""
    try:
        check_call_override(item, "set")
    except ConfigError as exc:
        raise UsageError(exc.message) from None


def _describe(error: Any, tool: ToolDef) -> str:
    where = ".".join(str(p) for p in error.path)
    if error.validator == "additionalProperties":
        known = ", ".join(tool.input_schema["properties"])
        extra = sorted(set(error.instance) - set(tool.input_schema["properties"]))
        return f"unknown argument '{_short(str(extra[0]))}'; expected: {known}"
    if error.validator == "required":
        return _short(error.message)
    expected = error.schema.get("type") or error.validator
    got = type(error.instance).__name__
    detail = {
        "type": f"expected {expected}, got {got}",
        "enum": f"expected one of {error.schema.get('enum')}",
        "minItems": f"expected {error.schema.get('minItems')} items, got {_len(error.instance)}",
        "maxItems": f"expected at most {error.schema.get('maxItems')} items",
    }.get(error.validator, _short(error.message))
    return f"argument '{where}': {detail}"


def _len(value: Any) -> int:
    return len(value) if isinstance(value, (list, str)) else 0


def _short(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[:limit] + "…"


def token_estimate(tools: Mapping[str, ToolDef]) -> dict[str, Any]:
    """What the planner pays for the tool list: compact JSON chars/4 and whitespace words.

    ``tokens`` is the larger of the two estimates (JSON punctuation makes
    chars/4 the more conservative one for schemas).
    """
    per_tool = {}
    for name, tool in tools.items():
        text = json.dumps(tool.listing(), separators=(",", ":"))
        per_tool[name] = {
            "chars": len(text),
            "words": len(text.replace('"', " ").replace(",", " ").split()),
            "tokens": max(round(len(text) / 4), len(text.split())),
        }
    return {
        "tools": per_tool,
        "chars": sum(t["chars"] for t in per_tool.values()),
        "tokens": sum(t["tokens"] for t in per_tool.values()),
    }
