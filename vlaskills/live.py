"""The robot's live cameras through MCP: ``vlaskills ros --mcp``.

One process, two faces over one skill server::

    main thread          MCP server (stdio, or streamable HTTP with --mcp-http)
                           │ tools/call find_object {query, camera?, fresh_frame?}
                           ▼
    NodeCamera.capture ── the node's frame wait (the same one its action goals use):
                           the latest frame no older than max_frame_age, else the
                           next one within frame_timeout; with fresh_frame the first
                           frame that arrives after the call began
                           │
    executor thread      VlaskillsNode: camera subscriptions, actions, lifecycle
                           ▼
                         node.runner: one inference queue and one set of loaded
                         models for ROS goals and MCP calls alike

The MCP face (:mod:`vlaskills.mcp`) and the ROS face (:mod:`vlaskills.ros`) never
import each other; this module composes them. Each of the node's cameras becomes an
MCP camera of the same name (:class:`NodeCamera`, a
:class:`~vlaskills.mcp.sources.LiveSource`); the first is the default. A frame's
``source`` is ``"<camera>:ros:<n> (<colour topic>)"``, its ``stamp_ns`` the image
header's stamp, so every answer says which image of which camera it used. Calls made
while the node is not active answer BACKEND_UNAVAILABLE; a camera with no recent frame
answers STALE_INPUT naming what is missing; the server keeps serving.

The MCP server reads no image files here: the robot's cameras are its only frames.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import threading
from collections.abc import Sequence
from typing import Any

from .failures import InputError, SkillFailure, UsageError
from .hints import Hint
from .mcp.cli import TOKEN_ENV  # the same variable as `vlaskills serve --http`
from .mcp.sources import Captured, FrameRequest
from .types import Frame

__all__ = ["NodeCamera", "add_mcp_arguments", "node_cameras", "run_live"]

log = logging.getLogger("vlaskills.live")


def add_mcp_arguments(parser: argparse.ArgumentParser) -> None:
    """``vlaskills ros``'s MCP options (the node's own options are vlaskills.ros.cli's)."""
    parser.add_argument(
        "--mcp",
        action="store_true",
        help="also serve the MCP tools on the node's live cameras (stdio: stdout is the "
        "protocol, logs go to stderr)",
    )
    parser.add_argument(
        "--mcp-http", action="store_true", help="MCP over streamable HTTP instead (implies --mcp)"
    )
    parser.add_argument("--mcp-host", default="127.0.0.1", help="MCP HTTP bind address")
    parser.add_argument("--mcp-port", type=int, default=8765, help="MCP HTTP port (0: any)")
    parser.add_argument(
        "--mcp-token",
        help=f"bearer token for MCP HTTP (default ${TOKEN_ENV}); required beyond loopback",
    )
    parser.add_argument(
        "--mcp-call-timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="an MCP call answers TIMEOUT after S seconds",
    )


# a goal's timeout field is no tool argument: an MCP planner calls again instead
_CALL_AGAIN = Hint.advice("call again: the camera may not have published yet")


class NodeCamera:
    """Camera ``name`` of a running :class:`~vlaskills.ros.node.VlaskillsNode` as an MCP
    live source. Thread-safe: every call reads the node's current inputs and settings
    (a reconfigure replaces them)."""

    def __init__(self, node: Any, name: str) -> None:
        self.node = node
        self.name = name

    def capture(self, request: FrameRequest) -> Captured | SkillFailure:
        node = self.node
        settings, actions = node.settings, node.actions
        if not node.active or settings is None or actions is None:
            return _inactive(node, {"camera": self.name})
        try:
            inputs = node.camera_inputs(self.name)
        except InputError as exc:  # the camera went away on a reconfigure
            return exc.to_failure({"camera": self.name, "cameras": node.camera_names()})
        # the node's own wait, so a call and a goal get the same frame for the same asks
        got = actions.wait_for_frame(
            inputs,
            settings,
            fresh=request.fresh,
            needs_depth=request.needs_depth,
            cancel=request.cancel,
            retry=_CALL_AGAIN,
        )
        if isinstance(got, SkillFailure):
            return dataclasses.replace(got, evidence={**got.evidence, "camera": self.name})
        frame = dataclasses.replace(got, source=f"{self.name}:{got.source}")
        return Captured(frame, None)  # the runtime's frames: TF at the image's stamp

    def latest(self) -> Frame:
        got = self.capture(FrameRequest(needs_depth=False))
        if isinstance(got, SkillFailure):
            raise InputError(got.message, got.hints, got.code)
        return got.frame

    def describe(self) -> dict[str, Any]:
        try:
            inputs = self.node.camera_inputs(self.name)
        except InputError:
            return {"name": self.name, "kind": "ros", "live": True}
        s = inputs.settings
        settings = self.node.settings
        return {
            "name": self.name,
            "kind": "ros",
            "live": True,
            "color_topic": s.color_topic,
            "depth_topic": s.depth_topic or None,
            "camera_info_topic": s.camera_info_topic or None,
            "max_frame_age_s": None if settings is None else settings.max_frame_age,
            "frame_timeout_s": None if settings is None else settings.frame_timeout,
        }


def node_cameras(node: Any) -> dict[str, NodeCamera]:
    """The node's cameras by name, the default (first) one first."""
    from .ros.params import DEFAULT_CAMERA, camera_names

    names = list(node.camera_names())
    if not names:  # not configured yet: the names its parameters declare
        names = camera_names(node.get_parameter("cameras").value) or [DEFAULT_CAMERA]
    return {name: NodeCamera(node, name) for name in names}


def _inactive(node: Any, evidence: dict[str, Any] | None = None) -> SkillFailure:
    from .ros.runner import node_inactive  # the node's own answer to a goal meanwhile

    return node_inactive(node.get_fully_qualified_name(), evidence)


def _runner_of(node: Any) -> Any:
    """The node's skill server while it is active, else why there is none."""
    runner = node.runner
    return runner if node.active and runner is not None else _inactive(node)


class _Stdout:
    """Keeps stray writes to fd 1 (a library's print, a DDS warning) off the MCP wire
    until the protocol takes it over: fd 1 points at stderr meanwhile."""

    def __init__(self) -> None:
        self._wire = os.dup(1)
        os.dup2(2, 1)

    def give_back(self) -> None:
        os.dup2(self._wire, 1)  # the SDK's stdio transport claims it and diverts it again
        os.close(self._wire)


def run_live(
    args: argparse.Namespace,
    node_name: str,
    parameters: dict[str, Any],
    ros_args: Sequence[str],
    autostart: bool = True,
) -> int:
    """Run the node and the MCP server on its cameras until the MCP client leaves (stdio),
    or until SIGINT/SIGTERM; returns the exit status as ``vlaskills ros`` does."""
    from .extras import require_extra

    require_extra("mcp", "mcp", "vlaskills ros --mcp (the MCP server)")
    from .mcp.http import is_loopback

    if not 0 <= args.mcp_port <= 65_535:
        raise UsageError(f"--mcp-port: expected 0..65535, got {args.mcp_port}")
    if not 0.0 < args.mcp_call_timeout <= 86_400.0:  # NaN fails too
        raise UsageError(
            f"--mcp-call-timeout: expected seconds in (0, 86400], got {args.mcp_call_timeout}"
        )
    http = bool(args.mcp_http)
    token = args.mcp_token or os.environ.get(TOKEN_ENV) or None
    if http and not is_loopback(args.mcp_host) and not token:
        raise InputError(
            f"--mcp-host {args.mcp_host} listens beyond loopback: a bearer token is required",
            hints=[Hint.fix_input(f"pass --mcp-token or set {TOKEN_ENV}", "token")],
        )
    from .ros.server import run_server

    stdout = None if http else _Stdout()

    def serve(node: Any, stop: threading.Event) -> None:
        from .mcp.server import build_server
        from .mcp.service import SkillService
        from .mcp.trees import TreeBook

        cameras = node_cameras(node)
        service = SkillService(
            cameras=cameras,
            runner=lambda: _runner_of(node),
            trees=TreeBook(),
            tree_timeout_s=args.mcp_call_timeout,
        )
        server = build_server(service, call_timeout_s=args.mcp_call_timeout)
        log.info("MCP tools %s on cameras %s", ", ".join(service.tools), ", ".join(cameras))
        if http:
            from .mcp.http import serve_http

            serve_http(server, args.mcp_host, args.mcp_port, token)
        else:
            assert stdout is not None
            stdout.give_back()
            _serve_stdio_until(server, stop)

    return run_server(node_name, parameters, ros_args, autostart, foreground=serve)


def _serve_stdio_until(server: Any, stop: threading.Event) -> None:
    """Serve one client on stdin/stdout until it disconnects or ``stop`` is set (a signal).

    The transport runs on a thread of its own: its stdin reader blocks in read(), which
    no cancellation interrupts, so on a signal the main thread leaves it behind (a daemon
    thread: the process still exits once the node has shut down)."""
    import anyio
    from mcp.server.stdio import stdio_server

    async def main() -> None:
        async with stdio_server() as (read_stream, write_stream):
            await server.run(read_stream, write_stream, server.create_initialization_options())

    done = threading.Event()

    def run() -> None:
        try:
            anyio.run(main)
        except Exception:  # a transport fault: logged, and the node stops with it
            log.exception("the MCP stdio server failed")
        finally:
            done.set()

    threading.Thread(target=run, name="vlaskills-mcp-stdio", daemon=True).start()
    while not stop.is_set() and not done.wait(0.2):
        pass
