"""Failure → exit status: one table for ``vlaskills``, ``python -m vlaskills.mcp``
and ``python -m vlaskills.ros``.

=====  ===========================================================================
0      success (a server that stops on SIGINT/SIGTERM it handles: a requested stop)
1      a skill failure or a broken set-up: NOT_FOUND, BACKEND_UNAVAILABLE (a model
       not in the cache), BACKEND_ERROR, ... (structured, on stdout with ``--json``)
2      a usage error, the call must change: an unknown option, a bad ``--config``
       key, an unusable input file (INVALID_INPUT, or any InputError/ConfigError)
130    interrupted: Ctrl-C reaching the command (CANCELLED)
=====  ===========================================================================
"""

from __future__ import annotations

from ..failures import (
    Cancelled,
    ConfigError,
    FailureCode,
    InputError,
    SkillFailure,
    VlaskillsError,
)

__all__ = ["EXIT_FAILURE", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "exit_status"]

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


def exit_status(outcome: SkillFailure | BaseException | None) -> int:
    """The exit status for a failure (None: success) or for the exception that ended a
    command. An InputError is a usage error whatever its code (depth without
    intrinsics is NO_CAMERA_INFO, and still the call's mistake)."""
    if outcome is None:
        return EXIT_OK
    if isinstance(outcome, (KeyboardInterrupt, Cancelled)):
        return EXIT_INTERRUPTED
    if isinstance(outcome, (InputError, ConfigError)):
        return EXIT_USAGE
    if isinstance(outcome, VlaskillsError):
        outcome = outcome.to_failure()
    if not isinstance(outcome, SkillFailure):
        return EXIT_FAILURE  # a bug (reported as BACKEND_ERROR)
    if outcome.code is FailureCode.INVALID_INPUT:
        return EXIT_USAGE
    if outcome.code is FailureCode.CANCELLED:
        return EXIT_INTERRUPTED
    return EXIT_FAILURE
