"""The face-neutral serving layer: the one path from a face to the skill table.

The CLI commands, the ROS runner and actions, the MCP service and the tree
leaves are thin adapters over this package: it runs a skill with a
:class:`~vlaskills.timing.RunContext`, turns every exception into the same
structured failure, and maps a failure to the same exit status everywhere.
"""

from __future__ import annotations

from .execute import execute, failure_of
from .status import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, exit_status

__all__ = [
    "EXIT_FAILURE",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "execute",
    "exit_status",
    "failure_of",
]
