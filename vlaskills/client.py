"""A planner-side client for ``vlaskills serve``, over the official MCP client.

::

    async with SkillClient.stdio() as robot:              # starts `python -m vlaskills.mcp`
        reply = await robot.find_object("mug", Source.file("kitchen.png"))
        if not reply.ok:
            for hint in reply.failure.recovery_hints():   # safe: the object asked for
                print(hint.action, hint.args, hint.text)

    async with SkillClient.http("http://127.0.0.1:8765/mcp", token="...") as robot: ...

Every skill answers with a :class:`Reply` (``ok`` true or false — a failure
is an answer, with evidence and hints to replan from). Hints are
:class:`~vlaskills.hints.Hint` data: ``recovery`` hints pursue the object
asked for, ``substitute`` hints name a different object in view, ``clarify``
hints ask which of the things the query names is meant (docs/hints.md).
A malformed call raises :class:`mcp.MCPError` (code -32602, ``data`` with
``code`` and ``hints``, the same hint objects).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from contextlib import AsyncExitStack
from dataclasses import dataclass, field
from typing import Any

from .failures import FailureCode
from .hints import Hint, HintAction, HintKind, overrides

__all__ = ["Failure", "Reply", "SkillClient", "Source"]

_INHERIT = ("VLASKILLS_", "XDG_", "ROS_", "OMP_", "ORT_")
_INHERIT_EXACT = ("PYTHONPATH", "VIRTUAL_ENV", "LD_LIBRARY_PATH", "AMENT_PREFIX_PATH")


@dataclass(frozen=True)
class Source:
    """Where the frame comes from: image (+ depth) files, or a camera (``fresh``: a live
    camera's frame taken after the call began, ``fresh_frame``)."""

    image: str | None = None
    depth: str | None = None
    intrinsics: tuple[float, float, float, float] | None = None
    depth_scale: float | None = None
    camera: str | None = None
    fresh: bool = False

    @classmethod
    def file(
        cls,
        image: str,
        depth: str | None = None,
        intrinsics: Sequence[float] | None = None,
        depth_scale: float | None = None,
    ) -> Source:
        k = None if intrinsics is None else tuple(float(v) for v in intrinsics)
        return cls(str(image), None if depth is None else str(depth), k, depth_scale)  # type: ignore[arg-type]

    @classmethod
    def live(cls, camera: str | None = None, fresh: bool = False) -> Source:
        """A camera of the server (None: its default, the first); ``fresh``: wait for a
        frame newer than the call (live cameras, e.g. ``vlaskills ros --mcp``)."""
        return cls(camera=camera, fresh=fresh)

    def arguments(self) -> dict[str, Any]:
        args: dict[str, Any] = {
            "image": self.image,
            "depth": self.depth,
            "intrinsics": None if self.intrinsics is None else list(self.intrinsics),
            "depth_scale": self.depth_scale,
            "camera": self.camera,
            "fresh_frame": True if self.fresh else None,
        }
        return {k: v for k, v in args.items() if v is not None}


@dataclass(frozen=True)
class Failure:
    """A skill failure as the planner receives it."""

    code: FailureCode
    message: str
    evidence: Mapping[str, Any] = field(default_factory=dict)
    hints: tuple[Hint, ...] = ()

    def recovery_hints(self) -> list[Hint]:
        """Hints that pursue the object asked for, in order: safe to follow."""
        return [h for h in self.hints if h.kind is HintKind.RECOVERY]

    def substitutes(self) -> list[Hint]:
        """Different objects in view (change_query): only if another object will do."""
        return [h for h in self.hints if h.kind is HintKind.SUBSTITUTE]

    def clarifications(self) -> list[Hint]:
        """Which of the things the query names is meant (change_query): choose knowingly."""
        return [h for h in self.hints if h.kind is HintKind.CLARIFY]

    def suggested_queries(self, *, substitutes: bool = False) -> list[str]:
        """The queries recovery hints suggest (``change_query`` args), in order; with
        ``substitutes`` also the different objects in view."""
        kinds = {HintKind.RECOVERY} | ({HintKind.SUBSTITUTE} if substitutes else set())
        return [
            str(h.args["query"])
            for h in self.hints
            if h.action is HintAction.CHANGE_QUERY and h.kind in kinds
        ]

    def suggested_settings(self) -> list[str]:
        """The overrides recovery ``retry_with`` hints suggest, as ``key=value`` for ``set``."""
        return [o for h in self.recovery_hints() for o in overrides(h)]

    def candidates_to_verify(self) -> list[Hint]:
        """Recovery ``verify_candidate`` hints: call verify_object with their description
        and box (:meth:`SkillClient.verify_hint`)."""
        return [h for h in self.recovery_hints() if h.action is HintAction.VERIFY_CANDIDATE]

    def seen(self) -> list[Mapping[str, Any]]:
        """What the robot saw instead: evidence candidates (label, score, bbox, ...)."""
        return list(self.evidence.get("candidates", []))


@dataclass(frozen=True)
class Reply:
    """One tool answer in the DESIGN.md shape, typed."""

    ok: bool
    skill: str
    result: Mapping[str, Any] | None
    failure: Failure | None
    timing_ms: Mapping[str, float]
    frame: Mapping[str, Any]
    raw: Mapping[str, Any]

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Reply:
        f = data.get("failure")
        failure = None
        if f is not None:
            failure = Failure(
                FailureCode(f["code"]),
                f["message"],
                f.get("evidence", {}),
                tuple(_hint(h) for h in f.get("hints", [])),
            )
        return cls(
            bool(data["ok"]),
            str(data.get("skill", "")),
            data.get("result"),
            failure,
            data.get("timing_ms", {}),
            data.get("frame", {}),
            data,
        )

    @property
    def target(self) -> Mapping[str, Any] | None:
        """The located object (find, ground, localize, verify, grasp), when ok."""
        return None if self.result is None else self.result.get("target")


def _hint(data: Any) -> Hint:
    """A hint from the JSON; a string (a contract-1 server) is advice."""
    return Hint.advice(data) if isinstance(data, str) else Hint.from_json(data)


def _only_leaf(group: BaseExceptionGroup) -> BaseException | None:
    leaves: list[BaseException] = []
    stack: list[BaseException] = [group]
    while stack:
        item = stack.pop()
        if isinstance(item, BaseExceptionGroup):
            stack.extend(item.exceptions)
        else:
            leaves.append(item)
    return leaves[0] if len(leaves) == 1 else None


class SkillClient:
    """A connection to a vlaskills MCP server with one typed method per skill."""

    def __init__(self, server: Any, *, http_headers: Mapping[str, str] | None = None) -> None:
        """``server``: an MCP URL, or ``mcp.StdioServerParameters``."""
        self._server = server
        self._headers = dict(http_headers or {})
        self._stack: AsyncExitStack | None = None
        self._client: Any = None

    @classmethod
    def stdio(
        cls,
        *serve_args: str,
        command: Sequence[str] | None = None,
        env: Mapping[str, str] | None = None,
        cwd: str | None = None,
    ) -> SkillClient:
        """Start the server as a subprocess on stdio (default ``python -m vlaskills.mcp``).

        The subprocess inherits this process's VLASKILLS_*, XDG_*, ROS_* and
        PYTHONPATH variables (the SDK itself passes only PATH, HOME and the like).
        """
        from .extras import require_extra

        require_extra("mcp", "mcp", "the MCP client (vlaskills.client)")
        from mcp import StdioServerParameters

        argv = list(command or [sys.executable, "-m", "vlaskills.mcp"]) + list(serve_args)
        # the SDK passes only a minimal environment; keep what vlaskills reads
        inherited = {
            k: v for k, v in os.environ.items() if k.startswith(_INHERIT) or k in _INHERIT_EXACT
        }
        params = StdioServerParameters(
            command=argv[0], args=argv[1:], env={**inherited, **(env or {})}, cwd=cwd
        )
        return cls(params)

    @classmethod
    def http(cls, url: str, token: str | None = None) -> SkillClient:
        """Connect to ``vlaskills serve --http`` at ``url`` (``.../mcp``)."""
        return cls(url, http_headers={"Authorization": f"Bearer {token}"} if token else None)

    async def __aenter__(self) -> SkillClient:
        from .extras import require_extra

        require_extra("mcp", "mcp", "the MCP client (vlaskills.client)")
        from mcp import Client

        stack = AsyncExitStack()
        await stack.__aenter__()
        try:
            target = self._server
            if isinstance(target, str) and self._headers:
                import httpx2  # the MCP SDK's HTTP client
                from mcp.client.streamable_http import streamable_http_client

                timeout = httpx2.Timeout(30.0, read=300.0)  # the SDK's defaults
                http = await stack.enter_async_context(
                    httpx2.AsyncClient(headers=self._headers, timeout=timeout)
                )
                target = streamable_http_client(target, http_client=http)
            self._client = await stack.enter_async_context(Client(target))
        except BaseExceptionGroup as group:  # the SDK's task groups wrap one real error
            await stack.aclose()
            leaf = _only_leaf(group)
            if leaf is None:
                raise
            raise leaf from group
        except BaseException:
            await stack.aclose()
            raise
        self._stack = stack
        return self

    async def __aexit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        stack, self._stack, self._client = self._stack, None, None
        if stack is None:
            return
        try:
            await stack.__aexit__(exc_type, exc, tb)
        except BaseExceptionGroup as group:
            if exc is None or _only_leaf(group) is not exc:
                raise
            # the body's own exception, wrapped on its way out: let it propagate unwrapped

    @property
    def target(self) -> Any:
        """What this client connects to: the URL, or the stdio server parameters."""
        return self._server

    @property
    def mcp(self) -> Any:
        """The underlying ``mcp.Client`` (list_tools, read_resource, ...)."""
        if self._client is None:
            raise RuntimeError("use `async with SkillClient(...)` first")
        return self._client

    async def call(self, tool: str, arguments: Mapping[str, Any]) -> Reply:
        """Call any tool; a skill failure is a Reply with ok False, a bad call raises MCPError."""
        result = await self.mcp.call_tool(tool, dict(arguments))
        data = result.structured_content
        if data is None:  # a server that only sent text
            import json

            data = json.loads(result.content[0].text)
        return Reply.from_json(data)

    async def _skill(
        self, tool: str, args: dict[str, Any], source: Source | None, settings: Sequence[str]
    ) -> Reply:
        if source is not None:
            args.update(source.arguments())
        if settings:
            args["set"] = list(settings)
        return await self.call(tool, args)

    async def find_object(
        self, query: str, source: Source | None = None, settings: Sequence[str] = ()
    ) -> Reply:
        return await self._skill("find_object", {"query": query}, source, settings)

    async def ground_query(
        self, query: str, source: Source | None = None, settings: Sequence[str] = ()
    ) -> Reply:
        return await self._skill("ground_query", {"query": query}, source, settings)

    async def localize_pose(
        self, query: str, source: Source | None = None, settings: Sequence[str] = ()
    ) -> Reply:
        return await self._skill("localize_pose", {"query": query}, source, settings)

    async def verify_object(
        self,
        description: str,
        source: Source | None = None,
        *,
        query: str = "",
        box: Sequence[float] = (),
        settings: Sequence[str] = (),
    ) -> Reply:
        args: dict[str, Any] = {"description": description}
        if query:
            args["query"] = query
        if box:
            args["box"] = [float(v) for v in box]
        return await self._skill("verify_object", args, source, settings)

    async def verify_hint(
        self, hint: Hint, source: Source | None = None, settings: Sequence[str] = ()
    ) -> Reply:
        """Follow a ``verify_candidate`` hint: verify_object on its description and box."""
        if hint.action is not HintAction.VERIFY_CANDIDATE:
            raise ValueError(f"expected a verify_candidate hint, got {hint.action.value}")
        return await self.verify_object(
            hint.args["description"], source, box=hint.args["box"], settings=settings
        )

    async def propose_grasp(
        self,
        query: str,
        source: Source | None = None,
        *,
        max_opening: float = 0.0,
        settings: Sequence[str] = (),
    ) -> Reply:
        args: dict[str, Any] = {"query": query}
        if max_opening:
            args["max_opening"] = max_opening
        return await self._skill("propose_grasp", args, source, settings)

    async def run_tree(
        self, tree: str, query: str = "", source: Source | None = None, settings: Sequence[str] = ()
    ) -> Reply:
        return await self._skill("run_tree", {"tree": tree, "query": query}, source, settings)

    async def capabilities(self) -> dict[str, Any]:
        """Backends, vocabulary, latency and licences (the capabilities tool's result)."""
        result = await self.mcp.call_tool("capabilities", {})
        data: dict[str, Any] = result.structured_content
        return data
