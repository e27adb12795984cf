"""``python -m vlaskills.ros [options]``: the skill server node, as ``vlaskills ros``.

Runs through :func:`vlaskills.cli.run_command_line`: the same exit status as
``vlaskills`` for the same failure (2 an unknown option or a bad config key, 1 a
missing model when autostart activates the node).
"""

from __future__ import annotations

from ..cli import Parser, _common, run_command_line
from .cli import add_ros_arguments, cmd_ros


def main(argv: list[str] | None = None) -> int:
    parser = Parser(
        prog="python -m vlaskills.ros",
        description="Run vlaskills_node, the ROS 2 skill server (the same as `vlaskills ros`).",
    )
    add_ros_arguments(parser)
    _common(parser)
    return run_command_line(parser, argv, cmd_ros, skill="ros")


if __name__ == "__main__":
    raise SystemExit(main())
