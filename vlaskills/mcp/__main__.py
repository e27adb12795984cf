"""``python -m vlaskills.mcp [serve options]``: the same server as ``vlaskills serve``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..cli import _common, configure_logging
from ..failures import VlaskillsError
from .cli import add_arguments, run_serve


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m vlaskills.mcp", description="MCP server for LLM planners."
    )
    add_arguments(parser)
    _common(parser)
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    try:
        return run_serve(args)
    except VlaskillsError as exc:
        print(f"{exc.code}: {exc.message}", file=sys.stderr)
        for hint in exc.hints:
            print(f"  hint: {hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
