"""``python -m vlaskills.ros [options]``: the skill server node, as ``vlaskills ros``."""

from __future__ import annotations

import argparse
import sys

from ..cli import _common, configure_logging
from ..failures import VlaskillsError
from .cli import add_ros_arguments, cmd_ros


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m vlaskills.ros",
        description="Run vlaskills_node, the ROS 2 skill server (the same as `vlaskills ros`).",
    )
    add_ros_arguments(parser)
    _common(parser)
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    try:
        return cmd_ros(args)
    except VlaskillsError as exc:
        print(f"{exc.code}: {exc.message}", file=sys.stderr)
        return 1 if exc.code.value != "INVALID_INPUT" else 2


if __name__ == "__main__":
    raise SystemExit(main())
