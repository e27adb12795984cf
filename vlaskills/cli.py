"""The ``vlaskills`` command line (contract in DESIGN.md and docs/contract.md).

Exit status (:mod:`vlaskills.serving.status`, the same for ``python -m
vlaskills.mcp`` and ``python -m vlaskills.ros``, which run through
:func:`run_command_line` too): 0 success, 1 a skill failure or a broken set-up
(a model not in the cache), 2 a usage error (an unknown option, a bad
``--config`` key, an unusable input), 130 interrupted (Ctrl-C). With
``--json`` exactly one JSON object (the envelope) goes to stdout; logs go to
stderr. No traceback reaches the user: unexpected errors become BACKEND_ERROR
failures (``-v`` logs the traceback to stderr). When the reader of stdout goes
away (``vlaskills find ... --json | head -c 1``) the command stops quietly.

Files: images and depth maps are read only when they are regular files of at
most 128 MiB, configs and tree specs of at most 1 MiB (``vlaskills.io``); a FIFO
or a device is a usage error, never a read that blocks.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from . import commands
from .commands import SKILL_OF, report
from .failures import FailureCode, InputError, SkillFailure, UsageError
from .hints import Hint
from .ros.rosargs import split_ros_args
from .serving.status import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_USAGE, exit_status

__all__ = ["Parser", "UsageError", "build_parser", "main", "run_command_line"]

log = logging.getLogger("vlaskills")


class Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are :class:`UsageError` (argparse would print and
    exit 2 itself, without the ``--json`` envelope)."""

    def error(self, message: str) -> Any:
        raise UsageError(f"{self.prog}: {message}")


_Parser = Parser  # the name the sub-command modules used


def configure_logging(verbose: int) -> None:
    """Logs to stderr (stdout is for results): -v info, -vv debug."""
    logging.basicConfig(
        level=[logging.WARNING, logging.INFO, logging.DEBUG][min(verbose, 2)],
        stream=sys.stderr,
        format="%(levelname)s %(name)s: %(message)s",
    )


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config", metavar="FILE", help="config YAML (default: config/default.yaml)"
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key, e.g. detection.score_threshold=0.4",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (to stderr)")


def _frame_args(parser: argparse.ArgumentParser, depth_required: bool = False) -> None:
    parser.add_argument("image", help="colour image (PNG/JPEG; gray, RGBA, 16-bit converted)")
    parser.add_argument("--query", required=True, help="what to look for, e.g. 'coffee cup'")
    parser.add_argument(
        "--depth",
        required=depth_required,
        metavar="FILE",
        help="depth: 16-bit PNG (scaled by --depth-scale) or .npy metres",
    )
    parser.add_argument(
        "--depth-scale",
        type=float,
        default=0.001,
        metavar="S",
        help="metres per depth-PNG unit (default 0.001: millimetres)",
    )
    parser.add_argument(
        "--intrinsics",
        required=depth_required,
        metavar="FX,FY,CX,CY",
        help="pinhole intrinsics in pixels",
    )
    parser.add_argument(
        "--frame-id", default="camera_color_optical_frame", help="frame of the resulting pose"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="vlaskills", description="Perception skills for robots.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    find = sub.add_parser("find", help="find an object by description (pose with depth)")
    _frame_args(find)
    find.add_argument("--annotate", metavar="OUT.png", help="write an annotated image")
    _common(find)

    localize = sub.add_parser("localize", help="6D pose of an object from depth")
    _frame_args(localize, depth_required=True)
    _common(localize)

    grasp = sub.add_parser("grasp", help="a parallel-gripper grasp for an object (needs depth)")
    _frame_args(grasp, depth_required=True)
    grasp.add_argument("--max-opening", type=float, default=0.0, help="gripper opening in m")
    _common(grasp)

    verify = sub.add_parser("verify", help="check an object against a description")
    verify.add_argument("image", help="colour image")
    verify.add_argument("--query", required=True, help="the description, e.g. 'red cup'")
    verify.add_argument("--box", metavar="X1,Y1,X2,Y2", help="the object's box (else: found)")
    verify.add_argument("--object", default="", help="what to find (default: the noun)")
    _common(verify)

    tree = sub.add_parser("tree", help="run or show a behaviour tree spec (config/trees)")
    tree_sub = tree.add_subparsers(dest="tree_command", required=True, parser_class=Parser)
    run = tree_sub.add_parser("run", help="tick a tree on a frame until it finishes")
    run.add_argument("spec", help="tree spec YAML, e.g. config/trees/grasp_object.yaml")
    run.add_argument("--image", required=True, help="colour image")
    run.add_argument("--query", default="", help="the blackboard query for leaves without one")
    run.add_argument("--depth", metavar="FILE", help="depth image (PNG or .npy)")
    run.add_argument("--depth-scale", type=float, default=0.001, metavar="S")
    run.add_argument("--intrinsics", metavar="FX,FY,CX,CY")
    run.add_argument("--frame-id", default="camera_color_optical_frame")
    run.add_argument("--timeout", type=float, default=60.0, help="seconds before TIMEOUT")
    _common(run)
    show = tree_sub.add_parser("show", help="render a tree spec (ASCII, or --dot)")
    show.add_argument("spec")
    show.add_argument("--dot", action="store_true", help="Graphviz dot instead of text")
    _common(show)

    plugins = sub.add_parser("plugins", help="list backends by role")
    _common(plugins)

    models = sub.add_parser("models", help="list or pull models into the cache")
    models.add_argument("action", choices=["list", "pull", "check"])
    models.add_argument(
        "--role",
        help="check: a backend (sam_onnx), signature (sam_onnx.decoder) or role (detector)",
    )
    models.add_argument("names", nargs="*", help="models to pull (default: all)")
    models.add_argument("--force", action="store_true", help="pull again even if ready")
    _common(models)

    bench = sub.add_parser("bench", help="per-stage latency benchmark")
    bench.add_argument("--repeat", type=int, default=30, help="timed runs per measurement")
    bench.add_argument("--image", help="image to use (default: a 640x480 real photo)")
    bench.add_argument("--no-mcp", action="store_true", help="skip the MCP round-trip bench")
    _common(bench)

    from .mcp.cli import add_parser as add_serve_parser

    add_serve_parser(sub, _common)
    from .eval.cli import add_parser as add_eval_parser

    add_eval_parser(sub, _common)
    from .ros.cli import add_parsers as add_ros_parsers

    add_ros_parsers(sub, _common)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run_command_line(build_parser(), argv, _run)


def run_command_line(
    parser: argparse.ArgumentParser,
    argv: Sequence[str] | None,
    handler: Callable[[argparse.Namespace], int],
    skill: str | None = None,
) -> int:
    """Parse ``argv``, check it, run ``handler``: the one harness of ``vlaskills``,
    ``python -m vlaskills.mcp`` and ``python -m vlaskills.ros``, so a usage error, a bad
    config, a missing model and Ctrl-C end every one with the same exit status and
    (with ``--json``) the same envelope. ``skill`` names the envelope (default: the
    sub-command's skill)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        own, ros_args = split_ros_args(argv)  # `--ros-args ...` is rcl's, not argparse's
        args = parser.parse_args(own)
        if ros_args and not hasattr(args, "ros_args"):
            raise UsageError("--ros-args: only `vlaskills ros` takes ROS arguments")
        if ros_args:
            args.ros_args = ros_args
        check_numbers(args)
    except UsageError as exc:
        command = argv[0] if argv else ""
        return _usage_failure(parser, argv, exc, skill or SKILL_OF.get(command, command))
    configure_logging(args.verbose)
    name = skill or SKILL_OF.get(args.command, args.command)
    try:
        try:
            status = handler(args)
            sys.stdout.flush()  # a reader that left shows here, not at interpreter exit
            return status
        except BrokenPipeError:
            raise
        except KeyboardInterrupt:
            interrupted = SkillFailure(FailureCode.CANCELLED, "interrupted")
            return report(args, name, interrupted, EXIT_INTERRUPTED)
        except Exception as exc:  # the last line of defence: a structured failure
            from .serving import failure_of

            return report(args, name, failure_of(exc, name), exit_status(exc))
    except BrokenPipeError:
        # the reader left (`| head -c 1`): nothing more to say, and nowhere to say it
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the exit-time flush must not fail again
        os.close(devnull)
        return EXIT_FAILURE


# Numeric options and their valid ranges: (attribute, lowest, highest, lowest included).
# A NaN or inf, or a value outside, is a usage error before anything runs.
NUMBER_RANGES: dict[str, tuple[float, float, bool]] = {
    "call_timeout": (0.0, 86_400.0, False),  # serve: seconds per call; 0 would time out all
    "timeout": (0.0, 86_400.0, False),  # tree run: seconds
    "depth_scale": (0.0, 1_000.0, False),  # metres per depth unit
    "max_opening": (0.0, 10.0, True),  # grasp: metres; 0 takes the config's
    "repeat": (1.0, 100_000.0, True),  # bench: timed runs
    "port": (0.0, 65_535.0, True),  # serve --http: TCP port (0: any free one)
}


def check_numbers(args: argparse.Namespace) -> None:
    """UsageError naming the option when a numeric option is NaN, infinite or out of range."""
    for name, (low, high, low_ok) in NUMBER_RANGES.items():
        value = getattr(args, name, None)
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            continue
        inside = math.isfinite(value) and (low <= value if low_ok else low < value)
        if not inside or value > high:
            bound = f"{'>=' if low_ok else '>'} {low:g}"
            option = "--" + name.replace("_", "-")
            raise UsageError(f"{option}: expected a number {bound} and <= {high:g}, got {value}")
    config = getattr(args, "config", None)
    if config:
        from .io import check_text_file

        try:
            check_text_file(config, "config")
        except InputError as exc:
            raise UsageError(f"--config: {exc.message}") from exc


def _usage_failure(
    parser: argparse.ArgumentParser, argv: list[str], exc: UsageError, skill: str
) -> int:
    print(f"{exc}\n{parser.format_usage().strip()}", file=sys.stderr)
    if "--json" in argv:  # a planner parsing stdout still gets one structured object
        from .jsonio import envelope

        hints = exc.hints or (Hint.fix_input("see --help"),)
        failure = SkillFailure(exc.code, exc.message, hints=hints)
        print(json.dumps(envelope(skill, failure)))
    return EXIT_USAGE


def _run(args: argparse.Namespace) -> int:
    handlers: dict[str, Callable[[argparse.Namespace], int]] = {
        "find": commands.find,
        "localize": commands.localize,
        "verify": commands.verify,
        "grasp": commands.grasp,
        "tree": commands.tree,
        "serve": commands.serve,
        "eval": commands.evaluate,
        "plugins": commands.plugins,
        "models": commands.models,
        "bench": commands.bench,
    }
    from .ros.cli import HANDLERS as ROS_HANDLERS

    handlers.update(ROS_HANDLERS)
    return handlers[args.command](args)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
