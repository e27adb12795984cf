"""Hints: what a planner can do next after a failure, as data.

Each hint is an ``action`` from a small documented set, its ``args`` and a
``text`` any face may render. ``kind`` says whom it serves:

- ``recovery`` pursues the object asked for (rephrase to a label the query
  means, relax toward a detection of that label, confirm a more general
  label, look closer, fix the call or the set-up);
- ``substitute`` offers a *different* object that is in view. A planner that
  follows only recovery hints never ends on another object than it asked for;
  a substitute is for a planner (or a person) to choose knowingly.

Actions and their args (the contract; extend, never rename):

=================  ==============================================  ======================
action             args                                            the planner ...
=================  ==============================================  ======================
change_query       {"query": str}                                  calls again with query
retry_with         {"set": {config key: value}}                    calls again with set
verify_candidate   {"description": str, "box": [x1, y1, x2, y2]}   calls verify_object
move_camera        {"how": "closer" | "elsewhere" | "better_view"}  moves, then calls again
enable_backend     {"role": str, "backend": str}                   reconfigures the server
fix_input          {"argument": str} (may be empty)                corrects its call
fix_setup          {"command": str} (may be empty)                 runs the command
advice             {}                                              (a sentence for people)
=================  ==============================================  ======================
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

__all__ = ["Hint", "HintAction", "HintKind", "as_hint"]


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
    RECOVERY = "recovery"  # pursues the object asked for
    SUBSTITUTE = "substitute"  # a different object in view: choose knowingly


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

    @property
    def is_substitute(self) -> bool:
        return self.kind is HintKind.SUBSTITUTE

    def __str__(self) -> str:
        return self.text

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
    def change_query(cls, query: str, text: str, *, substitute: bool = False) -> Hint:
        kind = HintKind.SUBSTITUTE if substitute else HintKind.RECOVERY
        return cls(HintAction.CHANGE_QUERY, text, {"query": query}, kind)

    @classmethod
    def retry_with(cls, settings: Mapping[str, Any], text: str) -> Hint:
        return cls(HintAction.RETRY_WITH, text, {"set": dict(settings)})

    @classmethod
    def move_camera(cls, how: str, text: str) -> Hint:
        return cls(HintAction.MOVE_CAMERA, text, {"how": how})

    @classmethod
    def enable_backend(cls, role: str, backend: str, text: str) -> Hint:
        return cls(HintAction.ENABLE_BACKEND, text, {"role": role, "backend": backend})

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


def _plain(value: Any) -> Any:
    """JSON-ready args (tuples → lists, mappings → dicts)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value
