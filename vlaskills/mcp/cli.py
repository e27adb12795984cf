"""``vlaskills serve``: its argument parser and handler (light: the SDK loads on run).

Wired into :mod:`vlaskills.cli` with ``add_parser(sub, _common)`` and the
``serve`` handler :func:`run_serve`; ``python -m vlaskills.mcp`` runs the same.
"""

from __future__ import annotations

import argparse
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..failures import InputError
from ..hints import Hint

__all__ = ["TOKEN_ENV", "add_parser", "run_serve"]

TOKEN_ENV = "VLASKILLS_MCP_TOKEN"

log = logging.getLogger("vlaskills.mcp")


def add_parser(
    subparsers: Any, common: Callable[[argparse.ArgumentParser], None]
) -> argparse.ArgumentParser:
    """Add the ``serve`` sub-command; ``common`` adds --config/--set/--json/-v."""
    serve: argparse.ArgumentParser = subparsers.add_parser(
        "serve", help="MCP server for LLM planners (stdio; --http for streamable HTTP)"
    )
    add_arguments(serve)
    common(serve)
    return serve


def add_arguments(serve: argparse.ArgumentParser) -> None:
    serve.add_argument("--http", action="store_true", help="streamable HTTP instead of stdio")
    serve.add_argument("--host", default="127.0.0.1", help="HTTP bind address (default loopback)")
    serve.add_argument("--port", type=int, default=8765, help="HTTP port (0: any free port)")
    serve.add_argument(
        "--token",
        help=f"bearer token for HTTP (default ${TOKEN_ENV}); required beyond loopback",
    )
    serve.add_argument(
        "--camera",
        action="append",
        default=[],
        metavar="[NAME=]PATH",
        help="a directory of images (+ NAME_depth.png/.npy, intrinsics.txt) or a ROS 2 bag "
        "replayed as a camera; repeatable",
    )
    serve.add_argument(
        "--camera-fps",
        type=float,
        default=0.0,
        metavar="F",
        help="replay on the clock at F fps (default 0: the next frame on every call)",
    )
    serve.add_argument(
        "--intrinsics", metavar="FX,FY,CX,CY", help="camera intrinsics (else intrinsics.txt)"
    )
    serve.add_argument(
        "--depth-scale", type=float, default=0.001, help="metres per camera depth-PNG unit"
    )
    serve.add_argument(
        "--image-root",
        metavar="DIR",
        help="calls may name image/depth files under DIR only (default: no files, cameras only)",
    )
    serve.add_argument(
        "--allow-any-path",
        action="store_true",
        help="calls may name any file the server user can read (trusted single-user set-ups)",
    )
    serve.add_argument("--trees", metavar="DIR", help="tree specs for run_tree (config/trees)")
    serve.add_argument(
        "--call-timeout", type=float, default=120.0, metavar="S", help="TIMEOUT after S seconds"
    )
    serve.add_argument(
        "--warmup",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="load and warm every model (one pass each) and measure latency at startup, "
        "so the first call costs what later ones do (default; --no-warmup: on first use)",
    )


def _cameras(args: argparse.Namespace) -> dict[str, Any]:
    from .sources import open_camera

    cameras: dict[str, Any] = {}
    for item in args.camera:
        name, sep, path = item.partition("=")
        if not sep:
            name, path = "camera" if not cameras else f"camera{len(cameras)}", item
        if not name.isidentifier():
            raise InputError(f"--camera {item!r}: NAME must be an identifier")
        cameras[name] = open_camera(
            path,
            name,
            fps=args.camera_fps,
            depth_scale=args.depth_scale,
            intrinsics=args.intrinsics,
        )
    return cameras


def run_serve(args: argparse.Namespace) -> int:
    """Serve until the client disconnects (stdio) or the process is interrupted (HTTP)."""
    from ..extras import require_extra

    require_extra("mcp", "mcp", "vlaskills serve (the MCP server)")
    from ..runtime import Perception
    from .http import is_loopback

    token = args.token or os.environ.get(TOKEN_ENV) or None
    if args.http and not is_loopback(args.host) and not token:
        raise InputError(
            f"--host {args.host} listens beyond loopback: a bearer token is required",
            hints=[
                Hint.fix_input(f"pass --token or set {TOKEN_ENV}", "token"),
                Hint.fix_input("or bind to 127.0.0.1", "host"),
            ],
        )
    from .server import build_server, serve_stdio
    from .service import SkillService
    from .trees import TreeBook

    if args.image_root and args.allow_any_path:
        raise InputError("pass either --image-root DIR or --allow-any-path, not both")
    if args.image_root and not Path(args.image_root).is_dir():
        raise InputError(f"--image-root {args.image_root} is not a directory")
    perception = Perception.from_config(args.config, args.overrides)
    service = SkillService(
        perception,
        _cameras(args),
        trees=TreeBook(Path(args.trees) if args.trees else None),
        image_root=Path(args.image_root) if args.image_root else None,
        allow_any_path=args.allow_any_path,
        tree_timeout_s=args.call_timeout,
    )
    log.warning("file access: %s", service.file_access())
    if args.warmup:
        service.warm_up()
    server = build_server(service, call_timeout_s=args.call_timeout)
    log.info("tools: %s", ", ".join(service.tools))
    if args.http:
        from .http import serve_http

        serve_http(server, args.host, args.port, token)
    else:
        serve_stdio(server)
    return 0
