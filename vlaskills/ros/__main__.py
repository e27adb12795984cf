"""``python -m vlaskills.ros [options]``: the skill server node, as ``vlaskills ros``."""

from __future__ import annotations

import argparse
import logging
import sys

from ..failures import VlaskillsError
from .cli import add_ros_arguments, cmd_ros


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m vlaskills.ros",
        description="Run vlaskills_node, the ROS 2 skill server (the same as `vlaskills ros`).",
    )
    add_ros_arguments(parser)
    parser.add_argument("--config", metavar="FILE", help="vlaskills config YAML")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("-v", "--verbose", action="count", default=0)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
        stream=sys.stderr,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return cmd_ros(args)
    except VlaskillsError as exc:
        print(f"{exc.code}: {exc.message}", file=sys.stderr)
        return 1 if exc.code.value != "INVALID_INPUT" else 2


if __name__ == "__main__":
    raise SystemExit(main())
