"""Skill failures (data) and errors (exceptions).

Expected misses are *results*: a skill returns a :class:`SkillFailure` with a
:class:`FailureCode`, a one-line message, evidence of what was seen and hints a
planner can act on. Exceptions are for misuse and broken installs::

    VlaskillsError
    ├── ConfigError          a config key or value is wrong (names the key)
    ├── InputError           an input file or argument is unusable
    │   └── UsageError         a call that does not fit its interface (an unknown
    │                          option, tool or argument): the caller fixes the call
    ├── BackendError         a backend cannot run
    │   └── ModelMissingError  a model is not in the cache (names the fix)
    ├── Cancelled            the caller cancelled the run (at a stage boundary)
    └── TransformUnavailable no transform between two frames at a stamp
                             (vlaskills.perception.tf_buffer; code TF_UNAVAILABLE)

Each exception knows the failure code it maps to, so the CLI and servers
translate it into the same structured failure at their boundary.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from .hints import Hint, as_hint

__all__ = [
    "BackendError",
    "Cancelled",
    "ConfigError",
    "FailureCode",
    "InputError",
    "ModelMissingError",
    "SkillFailure",
    "UsageError",
    "VlaskillsError",
]


class FailureCode(StrEnum):
    """Why a skill did not succeed. Extend, never rename: planners match on these."""

    NOT_FOUND = "NOT_FOUND"
    AMBIGUOUS = "AMBIGUOUS"
    LOW_CONFIDENCE = "LOW_CONFIDENCE"
    VERIFICATION_FAILED = "VERIFICATION_FAILED"
    NO_DEPTH = "NO_DEPTH"
    DEPTH_INVALID = "DEPTH_INVALID"
    NO_CAMERA_INFO = "NO_CAMERA_INFO"
    STALE_INPUT = "STALE_INPUT"
    OUT_OF_RANGE = "OUT_OF_RANGE"
    GRASP_INFEASIBLE = "GRASP_INFEASIBLE"
    BACKEND_UNAVAILABLE = "BACKEND_UNAVAILABLE"
    BACKEND_ERROR = "BACKEND_ERROR"
    INVALID_INPUT = "INVALID_INPUT"
    TIMEOUT = "TIMEOUT"
    CANCELLED = "CANCELLED"
    TF_UNAVAILABLE = "TF_UNAVAILABLE"  # no camera → target transform at the image's stamp


@dataclass(frozen=True)
class SkillFailure:
    """A structured failure: what went wrong, what was seen, what to try next.

    evidence holds JSON-ready values (candidates with label, score, bbox and
    position when known); hints are next actions as data (:mod:`vlaskills.hints`;
    a bare sentence becomes an ``advice`` hint).
    """

    code: FailureCode
    message: str
    evidence: Mapping[str, Any] = field(default_factory=dict)
    hints: tuple[Hint, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "code", FailureCode(self.code))
        object.__setattr__(self, "hints", tuple(as_hint(h) for h in self.hints))
        if not self.message.strip():
            raise ValueError("message: expected a one-line explanation, got ''")

    def to_json(self) -> dict[str, Any]:
        return {
            "code": self.code.value,
            "message": self.message,
            "evidence": dict(self.evidence),
            "hints": [h.to_json() for h in self.hints],
        }

    def hint_texts(self) -> list[str]:
        """The hints as sentences (the CLI's rendering)."""
        return [h.text for h in self.hints]


class VlaskillsError(Exception):
    """Base of every exception vlaskills raises on purpose."""

    code: FailureCode = FailureCode.BACKEND_ERROR

    def __init__(self, message: str, hints: Sequence[Hint | str] = ()) -> None:
        super().__init__(message)
        self.message = message
        self.hints = tuple(as_hint(h) for h in hints)

    def to_failure(self, evidence: Mapping[str, Any] | None = None) -> SkillFailure:
        return SkillFailure(self.code, self.message, evidence or {}, self.hints)


class ConfigError(VlaskillsError):
    """A configuration key or value is invalid; the message names the key."""

    code = FailureCode.INVALID_INPUT


class InputError(VlaskillsError):
    """An input (file, image, depth, intrinsics, query) is unusable."""

    code = FailureCode.INVALID_INPUT

    def __init__(
        self,
        message: str,
        hints: Sequence[Hint | str] = (),
        code: FailureCode = FailureCode.INVALID_INPUT,
    ) -> None:
        super().__init__(message, hints)
        self.code = code


class UsageError(InputError):
    """A call that does not fit its interface: a command-line option, an MCP tool or
    its arguments. Every face answers it the same way: exit status 2 on a command
    line, an MCP error (-32602 with :meth:`data`) on the MCP server."""

    def data(self) -> dict[str, Any]:
        """``{"code", "hints"}``: the machine-readable part of an error reply."""
        return {"code": self.code.value, "hints": [h.to_json() for h in self.hints]}


class BackendError(VlaskillsError):
    """A backend failed to load or run."""

    code = FailureCode.BACKEND_ERROR


class ModelMissingError(BackendError):
    """A model file is missing or corrupt; the message names the command that fixes it."""

    code = FailureCode.BACKEND_UNAVAILABLE


class Cancelled(VlaskillsError):
    """The caller cancelled the run; raised at the next stage boundary."""

    code = FailureCode.CANCELLED
