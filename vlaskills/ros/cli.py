"""``vlaskills ros`` (the skill server node) and ``vlaskills replay BAG`` (skills over a bag).

Wired into :mod:`vlaskills.cli` by :func:`add_parsers` and :data:`HANDLERS`.
Importing this module imports neither rclpy nor rosbags: the core command
line works without the ``ros`` extra, and these commands say how to get it.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..failures import BackendError, FailureCode, InputError
from ..serving.status import EXIT_FAILURE, EXIT_OK

__all__ = ["HANDLERS", "add_parsers", "add_ros_arguments", "cmd_replay", "cmd_ros"]

_ROS_MISSING = (
    "ROS 2 is not installed: pip install -e '.[ros]' then scripts/build_interfaces.sh "
    "(make setup does both)"
)


def add_ros_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--node-name", default="vlaskills_node", help="ROS node name")
    parser.add_argument(
        "--params-file", metavar="YAML", help="ROS parameters, e.g. config/ros_params.yaml"
    )
    parser.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="a ROS parameter, e.g. -p target_query:=mug (YAML value)",
    )
    parser.add_argument(
        "--no-autostart",
        action="store_true",
        help="stay unconfigured (drive it with lifecycle transitions)",
    )
    parser.add_argument(
        "--localhost",
        action="store_true",
        help="keep DDS on the loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a random "
        "ROS_DOMAIN_ID unless set, config/fastdds_localhost.xml)",
    )
    from ..live import add_mcp_arguments  # --mcp: the MCP tools on the node's cameras

    add_mcp_arguments(parser)
    # what follows --ros-args is rcl's (namespace, remaps, -p, --params-file, --log-level):
    # run_command_line splits it off before argparse (vlaskills.ros.rosargs)
    parser.set_defaults(ros_args=[])
    parser.epilog = (
        "ROS arguments follow --ros-args, as with ros2 run: --ros-args -r __ns:=/robot1 "
        "-r __node:=NAME -r /camera/color/image_raw:=/head/rgb -p target_query:=mug "
        "--params-file FILE --log-level debug"
    )


def add_parsers(subparsers: Any, common: Callable[[argparse.ArgumentParser], None]) -> None:
    """Add ``ros`` and ``replay``; ``common`` adds --config/--set/--json/-v."""
    ros = subparsers.add_parser("ros", help="run the ROS 2 skill server (vlaskills_node)")
    add_ros_arguments(ros)
    common(ros)

    replay = subparsers.add_parser("replay", help="run a skill on every frame of a ROS 2 bag")
    replay.add_argument("bag", help="rosbag2 directory, .mcap or .db3")
    replay.add_argument("--query", default="", help="what to find; empty: every detection")
    replay.add_argument(
        "--skill",
        default="find_object",
        help="find_object, ground_query, localize_pose, verify_object (query = the "
        "description) or propose_grasp",
    )
    replay.add_argument("--color-topic", default="", help="default: the non-depth Image topic")
    replay.add_argument("--depth-topic", help="default: the Image topic named *depth*; '' none")
    replay.add_argument("--camera-info-topic", help="default: the colour's CameraInfo")
    replay.add_argument("--depth-scale", type=float, default=0.001, help="m per 16UC1 unit")
    replay.add_argument("--slop", type=float, default=0.02, help="s: colour/depth pairing")
    replay.add_argument("--every", type=int, default=1, help="process every N-th frame")
    replay.add_argument("--max-frames", type=int, default=0, help="stop after N (0: all)")
    common(replay)


def _parameters(args: argparse.Namespace) -> dict[str, Any]:
    import yaml

    parameters: dict[str, Any] = {}
    if args.config:
        parameters["config_file"] = str(Path(args.config).resolve())
    if args.overrides:
        parameters["overrides"] = list(args.overrides)
    for item in args.param:
        name, sep, raw = item.partition(":=")
        if not sep or not name.strip():
            raise InputError(f"-p {item!r}: expected NAME:=VALUE, e.g. target_query:=mug")
        try:
            parameters[name.strip()] = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError as exc:
            raise InputError(f"-p {name}: cannot parse value {raw!r}") from exc
    return parameters


def _ros_args(args: argparse.Namespace) -> list[str]:
    """The node's rcl arguments: ``--params-file`` given before ``--ros-args``, then the
    ROS sections as given. A global ``--log-level`` there sets the vlaskills loggers too."""
    from .rosargs import python_log_level

    ros_args = ["--ros-args", "--params-file", args.params_file] if args.params_file else []
    ros_args += list(getattr(args, "ros_args", []))
    level = python_log_level(ros_args)
    if level is not None:
        logging.getLogger("vlaskills").setLevel(level)
    return ros_args


def cmd_ros(args: argparse.Namespace) -> int:
    if args.localhost:
        from .env import localhost_env

        localhost_env()
    try:
        import rclpy  # noqa: F401
        import vlaskills_interfaces  # noqa: F401
    except ImportError as exc:
        raise BackendError(f"{_ROS_MISSING} ({exc})") from exc
    from .server import run_server

    if args.params_file and not Path(args.params_file).is_file():
        raise InputError(f"--params-file {args.params_file} does not exist")
    ros_args = _ros_args(args)
    if getattr(args, "mcp", False) or getattr(args, "mcp_http", False):
        from ..live import run_live

        return run_live(args, args.node_name, _parameters(args), ros_args, not args.no_autostart)
    return run_server(args.node_name, _parameters(args), ros_args, not args.no_autostart)


def _skill_args(skill: str, query: str) -> dict[str, Any]:
    from ..skills.registry import SKILLS

    if skill not in SKILLS:
        raise InputError(f"--skill: unknown skill '{skill}'; known: {', '.join(SKILLS)}")
    return {"description": query} if skill == "verify_object" else {"query": query}


def cmd_replay(args: argparse.Namespace) -> int:
    try:
        import rosbags  # noqa: F401
    except ImportError as exc:
        raise BackendError(f"replay needs rosbags: {_ROS_MISSING}") from exc
    from ..runtime import Perception
    from .bags import frame_json, replay

    skill = args.skill if args.query else None
    skill_args = _skill_args(args.skill, args.query) if args.query else {}
    perception = Perception.from_config(args.config, args.overrides)
    frames: list[dict[str, Any]] = []
    for item in replay(
        args.bag,
        perception,
        skill,
        skill_args,
        color_topic=args.color_topic,
        depth_topic=args.depth_topic,
        camera_info_topic=args.camera_info_topic,
        depth_scale=args.depth_scale,
        slop=args.slop,
        every=args.every,
        max_frames=args.max_frames,
    ):
        row = frame_json(item, skill)
        frames.append(row)
        if not args.json:
            print(_line(row))
    failed: dict[str, int] = {}
    for row in frames:
        if not row["ok"]:
            code = str(row.get("failure", {}).get("code", FailureCode.BACKEND_ERROR.value))
            failed[code] = failed.get(code, 0) + 1
    succeeded = len(frames) - sum(failed.values())
    summary = {"frames": len(frames), "succeeded": succeeded, "failed": failed}
    if args.json:
        print(
            json.dumps(
                {
                    "ok": not failed,
                    "skill": skill or "detect",
                    "bag": str(args.bag),
                    "frames": frames,
                    "summary": summary,
                }
            )
        )
    else:
        print(
            f"{summary['frames']} frames, {summary['succeeded']} succeeded"
            + (f"; failures: {failed}" if failed else ""),
            file=sys.stderr,
        )
    return EXIT_OK if not failed else EXIT_FAILURE


def _line(row: dict[str, Any]) -> str:
    start = f"#{row['index']} {row['stamp']:.3f}"
    if "detections" in row:
        seen = ", ".join(f"{d['label']} {d['score']:.2f}" for d in row["detections"])
        return f"{start} detections: {seen or 'none'}"
    if row["ok"]:
        target = row["result"].get("target", {})
        found = f"{target.get('label')} {target.get('score', 0):.2f} at {target.get('bbox')}"
        return f"{start} {row['skill']}: {found}"
    failure = row["failure"]
    return f"{start} {row['skill']}: {failure['code']}: {failure['message']}"


HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {"ros": cmd_ros, "replay": cmd_replay}
