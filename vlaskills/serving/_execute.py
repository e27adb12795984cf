"""Running one skill: the skill table, a run context, every error as a failure."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

from ..failures import BackendError, FailureCode, SkillFailure, VlaskillsError
from ..runtime import Perception
from ..skills.registry import Outcome, run_skill
from ..timing import RunContext
from ..types import Frame

__all__ = ["execute", "failure_of"]

log = logging.getLogger("vlaskills.serving")


def failure_of(exc: BaseException, skill: str = "") -> SkillFailure:
    """The structured failure for an exception (the same at every face).

    A VlaskillsError carries its own code (INVALID_INPUT, BACKEND_UNAVAILABLE,
    CANCELLED, ...); anything else is a bug: logged (its traceback with ``-v``)
    and reported as BACKEND_ERROR, never a bare traceback in front of the user.
    """
    if isinstance(exc, VlaskillsError):
        return exc.to_failure()
    traceback = exc if log.isEnabledFor(logging.INFO) else None
    log.error("internal error in %s: %r", skill or "a skill", exc, exc_info=traceback)
    return BackendError(
        f"internal error: {type(exc).__name__}: {exc}",
        hints=("rerun with -vv (or read the server's log) for the traceback, and report it",),
    ).to_failure()


def execute(
    skill: str,
    perception: Perception,
    frame: Frame,
    args: Mapping[str, Any],
    context: RunContext,
) -> Outcome:
    """Run ``skill`` with the face's ``context`` (its cancel event and progress callback;
    :meth:`SkillServer.context` makes one); a miss, misuse, a backend fault or a cancel
    comes back as a failure."""
    try:
        return run_skill(skill, perception, frame, args, context)
    except Exception as exc:  # the boundary: every error becomes data
        failure = failure_of(exc, skill)
        if failure.code not in (FailureCode.CANCELLED, FailureCode.INVALID_INPUT):
            log.warning("%s failed: %s", skill, failure.message)
        return failure
