"""The face-neutral serving layer: the one path from a face to the skill table.

The CLI commands, the MCP service, the ROS actions, continuous mode and bag
replay are thin adapters over this package:

- :class:`SkillServer` (``server.py``): the runtime, its derived runtimes per
  override set, the inference queue (``queue.py``: bounded, first come first served,
  cancellable while waiting), the run context; ``run``/``run_tree``/``detect``;
- :func:`execute` (``_execute.py``): one skill run, every exception mapped to the
  same structured failure by :func:`failure_of` (tree leaves call it directly);
- :func:`envelope` (``_envelope.py``, built at the JSON edge): the one JSON answer of
  every face, with :data:`CONTRACT_VERSION`;
- :func:`exit_status` (``status.py``): failure → the same exit status everywhere.
"""

from __future__ import annotations

from typing import Any

from .status import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, exit_status

# the rest loads on first use: the exit table is all a command line needs before it
# runs anything, and _envelope.py/server.py import the tree runner, whose leaves import
# execute from here (`from vlaskills.serving import execute` must not be a cycle). The
# modules are private (_execute, not execute) so that importing one never rebinds the
# package attribute of the same name to the module
_LAZY = {
    "execute": "_execute",
    "failure_of": "_execute",
    "CONTRACT_VERSION": "_envelope",
    "envelope": "_envelope",
    "tree_envelope": "_envelope",
    "SkillServer": "server",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CONTRACT_VERSION",
    "EXIT_FAILURE",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "SkillServer",
    "envelope",
    "execute",
    "exit_status",
    "failure_of",
    "tree_envelope",
]
