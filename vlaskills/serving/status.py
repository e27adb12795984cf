"""Failure → exit status: one table for ``vlaskills``, ``python -m vlaskills.mcp``
and ``python -m vlaskills.ros``.

0 success; 2 a usage error (the call must change: INVALID_INPUT); 130 an
interrupt (Ctrl-C: CANCELLED); 1 any other failure (structured, on stdout
with ``--json``).
"""

from __future__ import annotations

from ..failures import FailureCode, SkillFailure

__all__ = ["EXIT_FAILURE", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "exit_status"]

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


def exit_status(failure: SkillFailure | None) -> int:
    if failure is None:
        return EXIT_OK
    if failure.code is FailureCode.INVALID_INPUT:
        return EXIT_USAGE
    if failure.code is FailureCode.CANCELLED:
        return EXIT_INTERRUPTED
    return EXIT_FAILURE
