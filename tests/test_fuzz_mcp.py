"""Property-based fuzzing of ``vlaskills serve`` over stdio: ONE server subprocess, ONE
session of the official ``mcp`` client, a few hundred generated tool calls (issue 11).

The calls are those of the in-process suite (tests/test_fuzz_api.py: skills, arguments
with zero to two mutations, ``set`` lists in and outside the per-call allow-list, wrong
types) plus unknown tools, generated ``image``/``depth``/``intrinsics`` values (good
files under the image root, absent ones, paths outside the root, ``~``,
``/proc/self/environ``, a NUL, a 4,097-character path, a directory, a symlink loop,
``10**400``) and ``run_tree``.

The contract, for every call (each within ``DEADLINE`` seconds):

- a tool result that is not ``isError``, whose structured content is the envelope
  (``ok`` with ``result`` or ``failure``), never BACKEND_ERROR; or an MCP error
  -32602 (invalid params) whose data code is not BACKEND_ERROR;
- a long value (≥ 1,000 characters) never comes back whole;
- the server keeps serving: every 100 calls and at the end a good call finds the
  coffee cup.

500 calls (``VLASKILLS_FUZZ_SCALE=10``: 5,000), ``VLASKILLS_FUZZ_SEED`` fixes the seed.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("hypothesis")

from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st
from test_fuzz_api import SCALE, SEED, boxes, mcp_calls, scalars

pytestmark = [pytest.mark.slow, pytest.mark.model]

EXAMPLES = 500 * SCALE
DEADLINE = 60.0
LONG = 1_000
INVALID_PARAMS = -32602
FACE = "MCP stdio (one session)"


@pytest.fixture(scope="module")
def root(samples: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The server's image root: the sample frames and some bad files."""
    d = tmp_path_factory.mktemp("mcp_fuzz_root")
    for name in ("coffee.png", "motorcycle.png", "motorcycle_depth.png", "motorcycle_depth.npy"):
        (d / name).write_bytes((samples / name).read_bytes())
    (d / "empty.png").write_bytes(b"")
    (d / "text.png").write_text("not an image\n")
    (d / "folder").mkdir()
    (d / "loop.png").symlink_to(d / "loop.png")
    (d / "outside.png").symlink_to("/etc/passwd")
    os.mkfifo(d / "fifo.png")
    return d


@pytest.fixture(scope="module")
def session(root: Path, fuzz_tally: Any) -> Iterator[Any]:
    """One `vlaskills serve --image-root ROOT` and one client session, driven from
    synchronous test code through an anyio portal."""
    from anyio.from_thread import start_blocking_portal
    from mcp import Client

    from vlaskills.client import SkillClient

    params = SkillClient.stdio(
        "--image-root", str(root), command=[sys.executable, "-m", "vlaskills", "serve"]
    ).target
    start = time.perf_counter()
    with start_blocking_portal() as portal:
        with portal.wrap_async_context_manager(Client(params)) as client:
            yield portal, client
    fuzz_tally.timed(FACE, time.perf_counter() - start, SEED)


def _paths(root: Path) -> st.SearchStrategy[Any]:
    good = [str(root / "coffee.png")] * 3 + [str(root / "motorcycle.png")]
    bad = [
        str(root / "missing.png"), str(root / "empty.png"), str(root / "text.png"),
        str(root / "folder"), str(root / "loop.png"), str(root / "outside.png"),
        str(root / "fifo.png"), str(root / "motorcycle_depth.npy"), "~", "~/.bashrc",
        "/proc/self/environ", "/etc/passwd", f"{root}/../../etc/passwd", "coffee.png",
        str(root / "a\x00b.png"), str(root / ("x" * 4_097)), "", "/dev/zero",
    ]  # fmt: skip
    return st.one_of(st.sampled_from(good), st.sampled_from(bad), scalars)


@st.composite
def tool_calls(draw: Any, root: Path) -> tuple[str, dict[str, Any]]:
    kind = draw(st.integers(0, 19))
    if kind == 0:
        return draw(st.sampled_from(["teleport", "capabilities", "", "os.system"])), {}
    name, args = draw(mcp_calls())
    if kind == 1:
        name = "run_tree"
        args = {
            "tree": draw(st.sampled_from(["find_and_localize", "grasp_object", "../x", "nope"])),
            **args,
        }
    if draw(st.integers(0, 4)):
        args["image"] = (
            draw(_paths(root)) if draw(st.integers(0, 2)) == 0 else str(root / "coffee.png")
        )
    if draw(st.integers(0, 3)) == 0:
        args["image"] = str(root / "motorcycle.png")
        args["depth"] = draw(
            st.one_of(st.sampled_from([str(root / "motorcycle_depth.png")] * 3), _paths(root))
        )
        args["intrinsics"] = draw(
            st.one_of(
                st.just([572.4, 573.6, 325.3, 242.0]),
                boxes,
                st.just([10**400, 1, 1, 1]),
                st.just([1e-300, 1e-300, 0, 0]),
            )
        )
    return name, args


def _long_values(value: Any) -> Iterator[str]:
    if isinstance(value, str):
        if len(value) >= LONG:
            yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _long_values(v)
    elif isinstance(value, list):
        if len(value) >= LONG:
            yield json.dumps(value)[:LONG]
        for v in value[:50]:
            yield from _long_values(v)


def _good_call(session: Any, root: Path) -> None:
    portal, client = session
    reply = portal.call(
        _call, client, "find_object", {"query": "cup", "image": str(root / "coffee.png")}
    )
    assert reply.is_error is False and reply.structured_content["ok"] is True, reply


async def _call(client: Any, name: str, args: dict[str, Any]) -> Any:
    import anyio

    with anyio.fail_after(DEADLINE):
        return await client.call_tool(name, args)


def test_one_stdio_session_answers_generated_tool_calls(session, root, fuzz_tally):
    from mcp import MCPError

    portal, client = session
    _good_call(session, root)
    count = [0]

    @seed(SEED)
    @settings(
        max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck)
    )
    @given(call=tool_calls(root))
    def case(call: tuple[str, dict[str, Any]]) -> None:
        name, args = call
        count[0] += 1
        if count[0] % 100 == 0:
            _good_call(session, root)  # still serving
        longs = list(_long_values(args))
        shown = json.dumps(args, default=repr)[:400]
        try:
            reply = portal.call(_call, client, name, args)
        except TimeoutError:
            pytest.fail(f"hang: {name} did not answer within {DEADLINE:.0f} s: {shown}")
        except MCPError as exc:
            assert exc.code == INVALID_PARAMS, (name, shown, exc.code, exc.message[:500])
            data = exc.data if isinstance(exc.data, dict) else {}
            assert data.get("code") != "BACKEND_ERROR", (name, shown, exc.message[:500])
            assert len(exc.message) < 2_000, "long values are never echoed"
            text = exc.message + json.dumps(exc.data, default=str)
            for value in longs:
                assert value[:LONG] not in text, f"a long value was echoed: {shown}"
            fuzz_tally.record(FACE, f"-32602 {data.get('code', '')}".strip())
            return
        assert reply.is_error is False, (name, shown, [c.text[:500] for c in reply.content])
        payload = reply.structured_content
        assert isinstance(payload, dict), payload
        if name == "capabilities":  # a description of the server, not a skill's envelope
            assert "vocabulary" in payload and "failure_codes" in payload, sorted(payload)
            fuzz_tally.record(FACE, "ok capabilities")
            return
        assert isinstance(payload.get("ok"), bool), (name, sorted(payload))
        assert ("result" if payload["ok"] else "failure") in payload, (name, sorted(payload))
        text = json.dumps(payload)
        for value in longs:
            assert value[:LONG] not in text, f"a long value was echoed: {shown}"
        if payload["ok"]:
            fuzz_tally.record(FACE, f"ok {name}")
        else:
            code = payload["failure"]["code"]
            assert code != "BACKEND_ERROR", (name, shown, payload["failure"]["message"][:500])
            fuzz_tally.record(FACE, f"failure {code}")

    case()
    _good_call(session, root)  # and serving after all of them
