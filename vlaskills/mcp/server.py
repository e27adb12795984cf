"""The MCP face of vlaskills: tools generated from the skill table, served with the official SDK.

:func:`build_server` binds a :class:`SkillService` to a low-level
``mcp.server.lowlevel.Server``:

- ``tools/list`` — the generated tools (schemas from the args dataclasses);
- ``tools/call`` — arguments checked against that schema on the event loop,
  then the skill runs in a worker thread. The result is a normal tool result
  whose structured content (and text) is the DESIGN.md payload ``{ok, skill,
  result | failure, timing_ms, frame}``; ``ok: false`` is a skill failure the
  planner replans from. A malformed call (unknown tool, wrong types, missing
  file, huge strings) is an MCP error (JSON-RPC -32602 with ``data.code`` and
  ``data.hints``, structured hints as in a failure), and the server keeps serving;
- MCP cancellation (``notifications/cancelled``) and the per-call timeout set
  the run's cancel event, which stops the skill at its next stage boundary;
- ``resources/read vlaskills://capabilities`` — the same object as the
  ``capabilities`` tool.

Transports: :func:`serve_stdio` here, :func:`vlaskills.mcp.http.serve_http`
for streamable HTTP.
"""

from __future__ import annotations

import json
import logging
import threading
from typing import Any

import anyio
import mcp_types as types
from mcp.server.lowlevel.server import Server
from mcp.server.stdio import stdio_server
from mcp.shared.exceptions import MCPError

from .. import __version__
from ..failures import BackendError, FailureCode, SkillFailure
from ..hints import Hint
from ..serving import envelope
from .service import SkillService, ToolCallError, cap

__all__ = ["CAPABILITIES_URI", "INSTRUCTIONS", "build_server", "serve_stdio"]

log = logging.getLogger(__name__)

CAPABILITIES_URI = "vlaskills://capabilities"
INSTRUCTIONS = (
    "Robot perception skills. Each tool returns {ok, skill, result|failure, timing_ms, frame}. "
    "ok:false is a normal answer: read failure.code, failure.evidence (what was seen: labels, "
    "scores, boxes in pixels xyxy, positions in metres) and failure.hints, then replan. Each "
    "hint is {action, args, text, kind}. action: change_query (call again with args.query), "
    'retry_with (call again with set: one "key=value" per entry of args.set), '
    "verify_candidate (call verify_object with args.description and args.box), move_camera "
    "(args.how), enable_backend, fix_input, fix_setup (args.command), advice. kind: recovery "
    "hints pursue the object you asked for: follow them freely; substitute hints name a "
    "different object in view: take one only if that object will do, and say you changed "
    "object; clarify hints ask which of the things your words name you mean: choose from your "
    "task, never the first by default. Any tool may also fail with STALE_INPUT (no recent "
    "camera frame: retry, or ask for the camera to be checked), TIMEOUT (retry later), "
    "BACKEND_UNAVAILABLE or BACKEND_ERROR (follow fix_setup hints, else report), CANCELLED. "
    "Call capabilities to learn the vocabulary and latency. Boxes: pixels [x1, y1, x2, y2]. "
    "Poses: metres, quaternions xyzw, in pose.frame_id: the camera optical frame (REP-103: "
    "x right, y down, z forward), or the base frame in *_in_base. frame: the image used "
    "(id, stamp_ns, source, frame_id)."
)


def _payload_result(payload: dict[str, Any], is_error: bool = False) -> types.CallToolResult:
    text = json.dumps(payload, separators=(",", ":"))
    return types.CallToolResult(
        content=[types.TextContent(type="text", text=text)],
        structured_content=payload,
        is_error=is_error,
    )


def _timeout_failure(tool: str, seconds: float) -> dict[str, Any]:
    failure = SkillFailure(
        FailureCode.TIMEOUT,
        f"{tool} did not finish within {seconds:g} s",
        hints=(
            Hint.advice("retry later"),
            Hint.retry_with({"segmenter.backend": "box"}, "use a faster segmenter (box masks)"),
        ),
    )
    return envelope(tool, failure)


def build_server(service: SkillService, *, call_timeout_s: float = 120.0) -> Server[Any]:
    """The MCP server for ``service`` (transport-independent)."""

    async def list_tools(
        ctx: Any, params: types.PaginatedRequestParams | None
    ) -> types.ListToolsResult:
        tools = [
            types.Tool(
                name=t.name,
                description=t.description,
                input_schema=t.input_schema,
                output_schema=t.output_schema,
                annotations=types.ToolAnnotations(read_only_hint=True),
            )
            for t in service.tools.values()
        ]
        return types.ListToolsResult(tools=tools)

    async def call_tool(ctx: Any, params: types.CallToolRequestParams) -> types.CallToolResult:
        name = params.name
        try:
            arguments = service.check(name, params.arguments)
        except ToolCallError as exc:
            log.info("rejected call to %s: %s", name[:80], exc.message)
            raise MCPError(types.INVALID_PARAMS, exc.message, exc.data()) from None
        cancel = threading.Event()
        try:
            with anyio.move_on_after(call_timeout_s) as scope:
                payload = await anyio.to_thread.run_sync(
                    service.call, name, arguments, cancel, abandon_on_cancel=True
                )
        except anyio.get_cancelled_exc_class():
            cancel.set()  # the planner cancelled: the worker stops at its next stage
            log.info("call to %s cancelled by the client", name)
            raise
        except ToolCallError as exc:
            raise MCPError(types.INVALID_PARAMS, exc.message, exc.data()) from None
        except Exception as exc:  # a bug: reported to the planner and logged, never silent
            log.exception("internal error in %s", name)
            failure = BackendError(
                cap(f"internal error: {type(exc).__name__}: {exc}"),
                hints=[Hint.advice("report it with the server log")],
            ).to_failure()
            return _payload_result(envelope(name, failure), True)
        if scope.cancelled_caught:
            cancel.set()
            return _payload_result(_timeout_failure(name, call_timeout_s))
        return _payload_result(payload)

    async def list_resources(
        ctx: Any, params: types.PaginatedRequestParams | None
    ) -> types.ListResourcesResult:
        resource = types.Resource(
            uri=CAPABILITIES_URI,
            name="capabilities",
            description="backends, vocabulary, latency, licences",
            mime_type="application/json",
        )
        return types.ListResourcesResult(resources=[resource])

    async def read_resource(
        ctx: Any, params: types.ReadResourceRequestParams
    ) -> types.ReadResourceResult:
        if str(params.uri) != CAPABILITIES_URI:
            raise MCPError(types.INVALID_PARAMS, f"unknown resource; known: {CAPABILITIES_URI}")
        data = await anyio.to_thread.run_sync(service.capabilities)
        contents = types.TextResourceContents(
            uri=CAPABILITIES_URI, mime_type="application/json", text=json.dumps(data)
        )
        return types.ReadResourceResult(contents=[contents])

    return Server(
        "vlaskills",
        version=__version__,
        instructions=INSTRUCTIONS,
        on_list_tools=list_tools,
        on_call_tool=call_tool,
        on_list_resources=list_resources,
        on_read_resource=read_resource,
    )


def serve_stdio(server: Server[Any]) -> None:
    """Serve one client on stdin/stdout until it disconnects (logs go to stderr)."""

    async def main() -> None:
        async with stdio_server() as (read_stream, write_stream):
            await server.run(read_stream, write_stream, server.create_initialization_options())

    anyio.run(main)
