"""``python -m vlaskills.mcp [serve options]``: the same server as ``vlaskills serve``.

Runs through :func:`vlaskills.cli.run_command_line`: the same exit status as
``vlaskills`` for the same failure (2 an unknown option or a bad config key, 1 a
missing model with ``--warmup``, 130 Ctrl-C).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..cli import Parser, _common, run_command_line
from .cli import add_arguments, run_serve


def main(argv: Sequence[str] | None = None) -> int:
    parser = Parser(prog="python -m vlaskills.mcp", description="MCP server for LLM planners.")
    add_arguments(parser)
    _common(parser)
    return run_command_line(parser, argv, run_serve, skill="serve")


if __name__ == "__main__":
    raise SystemExit(main())
