"""Running one tool call: arguments → frame → the skill server → the envelope.

Transport-free (no MCP types here), so the same path is tested in-process and
served over stdio or HTTP. :meth:`SkillService.call` runs in a worker thread;
the skill runs through :class:`vlaskills.serving.SkillServer` (one inference
at a time, runtimes per ``set`` cached), and a set ``cancel`` event stops it
at the next stage boundary. Misuse — arguments that do not fit, missing files,
unusable settings — raises :class:`~vlaskills.failures.UsageError`, which the
server turns into an MCP error (-32602 with ``data`` {code, hints}); skill
misses and backend faults are envelopes with ``ok: false``.

The frame is resolved before the call takes its place in the inference queue (a live
camera may wait for a new frame: that wait holds no other call up). The skill server
is the service's own, or one it is handed (``runner``: e.g. the ROS node's, so that
MCP calls and ROS goals share one inference queue and one set of loaded models; it
may be absent while the node is inactive: BACKEND_UNAVAILABLE).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..failures import (
    BackendError,
    Cancelled,
    ConfigError,
    FailureCode,
    InputError,
    SkillFailure,
    UsageError,
    VlaskillsError,
)
from ..hints import Hint
from ..runtime import Perception
from ..serving import CONTRACT_VERSION, envelope, tree_envelope
from ..serving.queue import QueueFull
from ..serving.server import SkillServer
from ..skills.registry import SKILLS
from ..sources import frame_ref
from ..types import Frame
from .capabilities import LatencyBook, capabilities, describe_perception, warm_up
from .sources import (
    MAX_ECHO_CHARS,
    Captured,
    FrameRequest,
    FrameSource,
    LiveSource,
    camera_for,
    frame_from_files,
)
from .tools import ToolDef, build_tools, check_arguments
from .trees import TreeBook

__all__ = ["MAX_MESSAGE_CHARS", "SkillService", "ToolCallError", "cap", "rejected"]

_DERIVED_CACHE = 16  # distinct `set` combinations whose runtimes are kept
# an error message quotes each value at most MAX_ECHO_CHARS (sources.short); the whole
# message, with its own words around them, stays under this
MAX_MESSAGE_CHARS = 2 * MAX_ECHO_CHARS + 200

# the MCP error of a malformed call: the one UsageError class (the name older callers use)
ToolCallError = UsageError


def cap(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` cut to ``limit`` characters, an ellipsis marking the cut."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


def rejected(error: VlaskillsError | SkillFailure) -> UsageError:
    """The MCP error for a malformed call: its code and hints kept, never a long echo (a
    100,000-number box or a 4,096-character path stays out of the planner's context
    and the logs, whichever layer quoted it)."""
    return UsageError(cap(error.message), [_capped(h) for h in error.hints], error.code)


class SkillService:
    """The skills behind the MCP tools, with their frame sources and latency book.

    File access: calls may name ``image``/``depth`` files only under ``image_root``,
    or anywhere with ``allow_any_path=True`` (a trusted single-user set-up); with
    neither, the service reads no files and serves its cameras only (the first is the
    default). ``runner``, instead of ``perception``: the skill server to run on, asked
    at every call (None while it is not serving).
    """

    def __init__(
        self,
        perception: Perception | None = None,
        cameras: Mapping[str, FrameSource] | None = None,
        *,
        runner: Callable[[], SkillServer | SkillFailure | None] | None = None,
        trees: TreeBook | None = None,
        image_root: Path | None = None,
        allow_any_path: bool = False,
        tree_timeout_s: float = 60.0,
    ) -> None:
        if image_root is not None and not Path(image_root).is_dir():
            raise InputError(f"--image-root {image_root} is not a directory")
        if runner is None:
            if perception is None:
                raise TypeError("SkillService: expected perception or runner")
            own = SkillServer(perception, cache_size=_DERIVED_CACHE)
            runner = lambda: own  # noqa: E731
        self._runner = runner
        self.cameras = dict(cameras or {})
        self.trees = trees or TreeBook()
        self.image_root = None if image_root is None else Path(image_root).resolve()
        self.allow_any_path = allow_any_path and image_root is None
        self.tree_timeout_s = tree_timeout_s
        current = runner()
        current = current if isinstance(current, SkillServer) else None
        self.tools: dict[str, ToolDef] = build_tools(
            list(self.cameras),
            self.trees.names,
            files=self.image_root is not None or self.allow_any_path,
            live=any(isinstance(c, LiveSource) for c in self.cameras.values()),
            labels=() if current is None else _labels(current.perception),
            base_frame="" if current is None else current.config.frames.base_frame,
        )
        self.latency = LatencyBook()
        self._static: dict[str, Any] | None = None
        self._static_lock = threading.Lock()

    def server_now(self) -> SkillServer | SkillFailure:
        """The skill server calls run on now, or why there is none (BACKEND_UNAVAILABLE:
        the runner's own explanation when it gives one)."""
        server = self._runner()
        if server is None:
            return SkillFailure(
                FailureCode.BACKEND_UNAVAILABLE,
                "the skill server is not active",
                hints=(Hint.advice("retry once the robot's perception node is active"),),
            )
        return server

    @property
    def server(self) -> SkillServer:
        """The skill server calls run on now; BackendError while there is none."""
        server = self.server_now()
        if isinstance(server, SkillFailure):
            raise BackendError(server.message, server.hints)
        return server

    @property
    def perception(self) -> Perception:
        return self.server.perception

    def check(self, name: str, arguments: Mapping[str, Any] | None) -> dict[str, Any]:
        """Validated arguments of a call to ``name`` (cheap: run it before any work)."""
        if name not in self.tools:
            raise rejected(
                UsageError(
                    f"unknown tool '{name[:80]}'; known: {', '.join(self.tools)}",
                    hints=(Hint.fix_input("call tools/list for the tool names", "name"),),
                )
            )
        try:
            return check_arguments(self.tools[name], arguments)
        except UsageError as exc:
            raise rejected(exc) from None

    def call(
        self, name: str, arguments: Mapping[str, Any], cancel: threading.Event | None = None
    ) -> dict[str, Any]:
        """Run a checked call; returns the envelope (``ok`` true or false)."""
        cancel = cancel or threading.Event()
        if name == "capabilities":
            return self.capabilities()
        server = self.server_now()
        if isinstance(server, SkillFailure):
            return envelope(name, server)
        got = self._frame(name, arguments, server, cancel)
        if isinstance(got, dict):  # the camera had no usable frame: its failure
            return _finished(got)
        queue = server.queue
        try:  # a cancelled call leaves the queue without running; a full queue answers now
            queue.enter(cancel)
        except QueueFull as exc:
            return envelope(name, exc.to_failure(), frame=frame_ref(got.frame))
        try:  # the latency book measures inference, not the queue
            if cancel.is_set():
                raise Cancelled("cancelled before it started")
            start = time.perf_counter()
            payload = self._run(server, name, arguments, got, cancel)
            self.latency.record(name, (time.perf_counter() - start) * 1000)
        finally:
            queue.release()
        return _finished(payload)

    def _frame(
        self,
        name: str,
        arguments: Mapping[str, Any],
        server: SkillServer,
        cancel: threading.Event,
    ) -> Captured | dict[str, Any]:
        """The call's frame (files or a camera), or the envelope of a camera's failure."""
        overrides = arguments.get("set", ())
        try:  # what the call names: its mistakes are the planner's to fix
            camera = camera_for(arguments, self.cameras)
            if arguments.get("fresh_frame") and not isinstance(camera, LiveSource):
                raise InputError("fresh_frame needs a live camera; a file or a replay is as it is")
            server.runtime_for(overrides)  # a bad `set` fails before any file is read
            if camera is None:
                return Captured(
                    frame_from_files(arguments, self.image_root, allow_any_path=self.allow_any_path)
                )
        except (InputError, ConfigError) as exc:
            raise rejected(exc) from None
        try:  # a camera without a usable frame (stale, no camera info) is a failure
            if isinstance(camera, LiveSource):
                spec = SKILLS.get(name)
                request = FrameRequest(
                    fresh=bool(arguments.get("fresh_frame", False)),
                    needs_depth=spec is None or spec.needs_depth,  # a tree may localize
                    cancel=cancel,
                )
                got = camera.capture(request)
                if isinstance(got, SkillFailure):
                    return envelope(name, got, frame={"source": camera.name})
                return got
            return Captured(camera.latest())
        except VlaskillsError as exc:
            return envelope(name, exc.to_failure(), frame={"source": camera.name})

    def _run(
        self,
        server: SkillServer,
        name: str,
        arguments: Mapping[str, Any],
        got: Captured,
        cancel: threading.Event,
    ) -> dict[str, Any]:
        overrides = arguments.get("set", ())
        captured: Frame = got.frame
        if name == "run_tree":
            try:
                outcome = server.run_tree(
                    self.trees.spec(arguments["tree"]),
                    captured,
                    query=arguments.get("query", ""),
                    overrides=overrides,
                    timeout_s=self.tree_timeout_s,
                    cancel=cancel,
                )
            except (InputError, ConfigError) as exc:
                raise rejected(exc) from None
            except VlaskillsError as exc:  # a backend that cannot run: a failure to read
                return envelope(name, exc.to_failure(), frame=frame_ref(captured))
            return tree_envelope(outcome, frame=frame_ref(captured))
        skill_fields = {f.name for f in fields(SKILLS[name].args)}
        skill_args = {k: v for k, v in arguments.items() if k in skill_fields}
        context = server.context(cancel)
        result = server.run(name, captured, skill_args, overrides, context, got.frames)
        if isinstance(result, SkillFailure) and result.code is FailureCode.INVALID_INPUT:
            raise rejected(result)
        return envelope(name, result, context.rounded(), frame=frame_ref(captured))

    def file_access(self) -> str:
        """One line for the start-up log and capabilities: which files calls may name."""
        if self.image_root is not None:
            return f"image files under {self.image_root} only"
        if self.allow_any_path:
            return "any file the server user can read (--allow-any-path)"
        return "no files (started without --image-root): cameras only"

    def warm_up(self) -> None:
        """Load the models and measure find_object once (what capabilities reports)."""
        with self.server.lock:
            if not self.latency.has("find_object"):
                warm_up(self.perception, self.latency)

    def capabilities(self) -> dict[str, Any]:
        """The capabilities object (the static part once, latency as of now); while there
        is no skill server, its failure envelope."""
        unavailable = self.server_now()
        if isinstance(unavailable, SkillFailure):
            return envelope("capabilities", unavailable)
        with self._static_lock:
            if self._static is None:
                self._static = describe_perception(self.perception)
        if not self.latency.has("find_object"):
            self.warm_up()
        return _finite(
            {
                "server": "vlaskills",
                "contract_version": CONTRACT_VERSION,
                "tools": list(self.tools),
                **capabilities(
                    self._static,
                    self.cameras,
                    self.trees.names,
                    self.latency,
                    "image_root"
                    if self.image_root is not None
                    else "any"
                    if self.allow_any_path
                    else "none",
                ),
            }
        )


def _finished(payload: dict[str, Any]) -> dict[str, Any]:
    """The envelope as sent: a failure's message capped, JSON-safe numbers."""
    failure = payload.get("failure")
    if isinstance(failure, dict) and isinstance(failure.get("message"), str):
        failure["message"] = cap(failure["message"])
    return _finite(payload)


def _labels(perception: Perception) -> tuple[str, ...] | None:
    """The detector's vocabulary for the tool descriptions (None: open; (): not known)."""
    try:
        labels = perception.detector.vocabulary
    except VlaskillsError:
        return ()
    return None if labels is None else tuple(labels)


def _capped(hint: Hint) -> Hint:
    """A hint whose sentence stays under the message cap (its args are the producer's)."""
    if len(hint.text) <= MAX_MESSAGE_CHARS:
        return hint
    return dataclasses.replace(hint, text=cap(hint.text))


def _finite(value: Any) -> Any:
    """JSON-safe: NaN and inf (no depth reading, an empty mask's residual) become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value
