"""Standard ROS arguments on the command line: ``vlaskills ros [OPTIONS] --ros-args ...``.

Everything from ``--ros-args`` up to a ``--`` (or the end) belongs to ROS, as
``ros2 run`` and launch files pass it; rcl reads it (``rclpy.init(args=...)``):

- ``-r __ns:=/robot1`` the node's namespace (absolute), ``-r __node:=name`` its name;
- ``-r FROM:=TO`` a topic, service or action remap (``-r /camera/color/image_raw:=/head/rgb``);
- ``-p NAME:=VALUE`` a parameter (YAML value), ``--params-file FILE``;
- ``--log-level LEVEL`` or ``--log-level LOGGER:=LEVEL`` (debug, info, warn, error, fatal).

The options before ``--ros-args`` (``--node-name``, ``-p``, ``--params-file``,
``--config``, ``--set``) still work and win over the ROS section's parameters: they
become the node's parameter overrides. A malformed ROS argument is a usage error
(INVALID_INPUT, exit status 2) carrying rcl's own reason, raised before any node
exists. Pure Python: imports no rclpy.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from itertools import pairwise

from ..failures import InputError
from ..hints import Hint

__all__ = ["ROS_ARGS", "python_log_level", "ros_args_error", "split_ros_args"]

ROS_ARGS = "--ros-args"
_END = "--"  # ends a ROS section, as rcl reads it

_USAGE = (
    "ROS arguments: -r FROM:=TO (a namespace is absolute: -r __ns:=/robot1), "
    "-p NAME:=VALUE, --params-file FILE, --log-level [LOGGER:=]LEVEL"
)

_PYTHON_LEVELS = {
    "debug": logging.DEBUG,
    "info": logging.INFO,
    "warn": logging.WARNING,
    "warning": logging.WARNING,
    "error": logging.ERROR,
    "fatal": logging.CRITICAL,
}


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``(the command's own arguments, the ROS sections)``: each ROS section runs from a
    ``--ros-args`` (kept) to a ``--`` (dropped) or the end; what follows a ``--`` is the
    command's again."""
    own: list[str] = []
    ros: list[str] = []
    inside = False
    for arg in argv:
        if arg == ROS_ARGS:
            inside = True
            ros.append(arg)
        elif inside and arg == _END:
            inside = False
        else:
            (ros if inside else own).append(arg)
    return own, ros


def python_log_level(ros_args: Sequence[str]) -> int | None:
    """The Python logging level of a global ``--log-level LEVEL`` in ``ros_args`` (the last
    one), so the vlaskills loggers follow rcl's; None without one."""
    level = None
    for flag, value in pairwise(ros_args):
        if flag == "--log-level" and ":=" not in value:
            level = _PYTHON_LEVELS.get(value.lower(), level)
    return level


def ros_args_error(exc: BaseException) -> InputError | None:
    """The usage error for rclpy's refusal of the ROS arguments (``rclpy.init`` raising
    RCLError "Couldn't parse ..." or UnknownROSArgsError); None for any other error."""
    name = type(exc).__name__
    text = str(exc)
    if name == "UnknownROSArgsError":
        unknown = re.findall(r"'([^']*)'", text) or [text]
        message = f"--ros-args: unknown ROS argument(s) {' '.join(unknown)}"
    elif name == "RCLError" and "Couldn't parse" in text:
        reason = text.split("failed to initialize rcl: ", 1)[-1]
        reason = re.split(r"\. Error:|, at /", reason, maxsplit=1)[0].rstrip(".")
        message = f"--ros-args: {reason}"
    else:
        return None
    return InputError(message, hints=(Hint.fix_input(_USAGE, "--ros-args"),))
