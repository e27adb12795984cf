"""Hints: what a planner can do next after a failure, as data.

Each hint is an ``action`` from a small documented set, its ``args`` and a
``text`` any face may render (docs/hints.md). ``kind`` says whom it serves:

- ``recovery`` pursues the object asked for: rephrase to a label the query
  means, relax toward a detection of that label that two detector members
  saw, confirm a candidate with verify_object, look closer, fix the call or
  the set-up. A planner that follows only recovery hints never ends on
  another object than it asked for (tests/skills/test_recovery_planner.py
  runs one over every labelled query of the real eval frames);
- ``substitute`` offers a *different* object that is in view ("dog" → the
  cat in view). Only for a planner (or a person) that chooses knowingly;
- ``clarify`` asks the planner to say which of the things its own words name
  it means: one of several objects ("the box" → "the box on the left") or
  one meaning of the word ("bike" → "bicycle" or "motorcycle", both in
  view). Each option is something the query names, never another object,
  but following one blindly picks for the asker: a planner follows a clarify
  hint only when its own task tells which (and never the first by default).

Actions and their args (the contract; extend, never rename):

=================  ================================================  ======================
action             args                                              the planner ...
=================  ================================================  ======================
change_query       {"query": str}                                    calls again with query
retry_with         {"set": {config key: value}}                      calls again with set
verify_candidate   {"description": str, "box": [x1, y1, x2, y2],     calls verify_object on
                   "label": str}                                     the box (pixels xyxy)
move_camera        {"how": "closer" | "back" | "elsewhere" |         moves, then calls again
                   "better_view"}
enable_backend     {"role": str, "backend": str}                     reconfigures the server
fix_input          {"argument": str} (may be empty)                  corrects its call
fix_setup          {"command": str} (may be empty)                   runs the command
advice             {}                                                (a sentence for people)
=================  ================================================  ======================

``text`` is a sentence for people and carries no face's syntax: the CLI
renders ``retry_with`` as ``--set key=value`` (:func:`render_cli`), the MCP
face sends the hint whole, ROS sends the sentences (and the whole hint in
``result_json``). Contract version 2: hints were strings before.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

__all__ = ["Hint", "HintAction", "HintKind", "as_hint", "overrides", "render_cli"]


class HintAction(StrEnum):
    CHANGE_QUERY = "change_query"
    RETRY_WITH = "retry_with"
    VERIFY_CANDIDATE = "verify_candidate"
    MOVE_CAMERA = "move_camera"
    ENABLE_BACKEND = "enable_backend"
    FIX_INPUT = "fix_input"
    FIX_SETUP = "fix_setup"
    ADVICE = "advice"


class HintKind(StrEnum):
    RECOVERY = "recovery"  # pursues the object asked for: safe to follow
    SUBSTITUTE = "substitute"  # a different object in view: choose knowingly
    CLARIFY = "clarify"  # one of the things the query names: the planner says which


MOVES = frozenset({"closer", "back", "elsewhere", "better_view"})


@dataclass(frozen=True)
class Hint:
    """One next action: machine-readable ``action``/``args``, and ``text`` for people."""

    action: HintAction
    text: str
    args: Mapping[str, Any] = field(default_factory=dict)
    kind: HintKind = HintKind.RECOVERY

    def __post_init__(self) -> None:
        object.__setattr__(self, "action", HintAction(self.action))
        object.__setattr__(self, "kind", HintKind(self.kind))
        if not isinstance(self.text, str) or not self.text.strip():
            raise ValueError("text: expected a sentence a person understands, got ''")
        if not isinstance(self.args, Mapping):
            raise ValueError(f"args: expected a mapping, got {type(self.args).__name__}")
        _check_args(self.action, self.args)

    @property
    def is_recovery(self) -> bool:
        return self.kind is HintKind.RECOVERY

    @property
    def is_substitute(self) -> bool:
        return self.kind is HintKind.SUBSTITUTE

    def __str__(self) -> str:
        return self.text

    def __hash__(self) -> int:  # args is a mapping: hash the JSON form
        return hash(json.dumps(self.to_json(), sort_keys=True))

    def to_json(self) -> dict[str, Any]:
        return {
            "action": self.action.value,
            "args": _plain(self.args),
            "text": self.text,
            "kind": self.kind.value,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Hint:
        return cls(
            HintAction(data["action"]),
            str(data["text"]),
            dict(data.get("args") or {}),
            HintKind(data.get("kind", HintKind.RECOVERY)),
        )

    # the common hints, so producers say what they mean in one line
    @classmethod
    def change_query(
        cls, query: str, text: str, *, substitute: bool = False, clarify: bool = False
    ) -> Hint:
        if substitute and clarify:
            raise ValueError("a hint is a substitute or a clarification, not both")
        kind = (
            HintKind.SUBSTITUTE
            if substitute
            else HintKind.CLARIFY
            if clarify
            else HintKind.RECOVERY
        )
        return cls(HintAction.CHANGE_QUERY, text, {"query": query}, kind)

    @classmethod
    def retry_with(cls, settings: Mapping[str, Any], text: str) -> Hint:
        return cls(HintAction.RETRY_WITH, text, {"set": dict(settings)})

    @classmethod
    def verify_candidate(cls, description: str, box: Any, text: str, label: str = "") -> Hint:
        """Confirm that the candidate at ``box`` (pixels xyxy) is ``description``."""
        args: dict[str, Any] = {
            "description": description,
            "box": [round(float(v), 1) for v in box],
        }
        if label:
            args["label"] = label
        return cls(HintAction.VERIFY_CANDIDATE, text, args)

    @classmethod
    def move_camera(cls, how: str, text: str) -> Hint:
        return cls(HintAction.MOVE_CAMERA, text, {"how": how})

    @classmethod
    def enable_backend(cls, role: str, backend: str, text: str) -> Hint:
        return cls(HintAction.ENABLE_BACKEND, text, {"role": role, "backend": backend})

    @classmethod
    def fix_input(cls, text: str, argument: str = "") -> Hint:
        return cls(HintAction.FIX_INPUT, text, {"argument": argument})

    @classmethod
    def fix_setup(cls, command: str, text: str) -> Hint:
        return cls(HintAction.FIX_SETUP, text, {"command": command})

    @classmethod
    def advice(cls, text: str) -> Hint:
        return cls(HintAction.ADVICE, text)


def as_hint(value: Hint | str) -> Hint:
    """A Hint; a bare sentence becomes ``advice`` (no action a planner can take by itself)."""
    if isinstance(value, Hint):
        return value
    if isinstance(value, str):
        return Hint.advice(value)
    raise TypeError(f"hint: expected a Hint or a sentence, got {type(value).__name__}")


def overrides(hint: Hint) -> list[str]:
    """A ``retry_with`` hint's settings as ``key=value`` overrides (``--set``, MCP ``set``)."""
    if hint.action is not HintAction.RETRY_WITH:
        return []
    return [f"{key}={_override_value(value)}" for key, value in hint.args["set"].items()]


def render_cli(hint: Hint) -> str:
    """The hint as the command line says it: the sentence, then the flags that do it.

    "relax the score threshold to 0.25: --set detection.score_threshold=0.25";
    a substitute says it is one ("substitute: ...").
    """
    text = hint.text
    if hint.kind is not HintKind.RECOVERY:
        text = f"{hint.kind.value}: {text}"
    args = hint.args
    if hint.action is HintAction.RETRY_WITH:
        return f"{text}: " + " ".join(f"--set {o}" for o in overrides(hint))
    if hint.action is HintAction.CHANGE_QUERY:
        return f"{text}: --query {_quote(args['query'])}"
    if hint.action is HintAction.VERIFY_CANDIDATE:
        box = ",".join(f"{float(v):g}" for v in args["box"])
        return f"{text}: vlaskills verify IMAGE --query {_quote(args['description'])} --box {box}"
    if hint.action is HintAction.FIX_SETUP and args.get("command"):
        command = str(args["command"])
        return text if command in text else f"{text}: {command}"
    return text


# what each action's args must hold: name → (type, required)
_ARGS: dict[HintAction, dict[str, tuple[type | tuple[type, ...], bool]]] = {
    HintAction.CHANGE_QUERY: {"query": (str, True)},
    HintAction.RETRY_WITH: {"set": (Mapping, True)},
    HintAction.VERIFY_CANDIDATE: {
        "description": (str, True),
        "box": ((list, tuple), True),
        "label": (str, False),
    },
    HintAction.MOVE_CAMERA: {"how": (str, True)},
    HintAction.ENABLE_BACKEND: {"role": (str, True), "backend": (str, True)},
    HintAction.FIX_INPUT: {"argument": (str, False)},
    HintAction.FIX_SETUP: {"command": (str, False)},
    HintAction.ADVICE: {},
}


def _check_args(action: HintAction, args: Mapping[str, Any]) -> None:
    spec = _ARGS[action]
    for name, (kind, required) in spec.items():
        if name not in args:
            if required:
                raise ValueError(f"{action.value} hint: expected args[{name!r}], got none")
            continue
        if not isinstance(args[name], kind):
            raise ValueError(
                f"{action.value} hint: args[{name!r}]: expected "
                f"{getattr(kind, '__name__', 'a list')}, got {type(args[name]).__name__}"
            )
    unknown = set(args) - set(spec)
    if unknown:
        raise ValueError(f"{action.value} hint: unknown args {sorted(unknown)}")
    if action is HintAction.CHANGE_QUERY and not args["query"].strip():
        raise ValueError("change_query hint: expected a query, got ''")
    if action is HintAction.RETRY_WITH and not args["set"]:
        raise ValueError("retry_with hint: expected at least one setting, got {}")
    if action is HintAction.VERIFY_CANDIDATE and len(args["box"]) != 4:
        raise ValueError(f"verify_candidate hint: box: expected 4 numbers, got {len(args['box'])}")
    if action is HintAction.MOVE_CAMERA and args["how"] not in MOVES:
        raise ValueError(
            f"move_camera hint: how: expected one of {sorted(MOVES)}, got {args['how']!r}"
        )


def _override_value(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    return json.dumps(_plain(value))  # JSON is YAML: lists and mappings parse back


def _quote(text: str) -> str:
    return "'" + text.replace("'", "'\\''") + "'"


def _plain(value: Any) -> Any:
    """JSON-ready args (tuples → lists, mappings → dicts)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value
