"""`vlaskills ros --mcp`: an MCP client answered from frames published on the ROS graph.

Three real processes on loopback DDS (a random domain): the node with its MCP server
on stdio (started by the official MCP client), a camera driver publishing the real
Middlebury RGB-D frame on two cameras when told to (tests/mcp/assets/ros_publisher.py,
stamps = the wall clock at publishing), and this test as the planner. The proof that an
answer comes from the live camera: the frame is published only after the call began,
and the answer names that frame's stamp.
"""

from __future__ import annotations

import importlib.util
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import anyio
import pytest
from mcp import MCPError, StdioServerParameters
from test_mcp_tool_listing import listing_tokens

from tests.mcp.conftest import ASSETS
from vlaskills.client import SkillClient, Source
from vlaskills.mcp.tools import LISTING_TOKEN_BUDGET

pytestmark = [pytest.mark.model, pytest.mark.ros]

NODE = "vlaskills_live_mcp_test"
INVALID_PARAMS = -32602
MOTORCYCLE_LABEL = "motorcycle"


@pytest.fixture(scope="module")
def ros_env() -> Iterator[dict[str, str]]:
    """The loopback DDS environment for the child processes (this process runs no rclpy);
    the Fast DDS shared-memory files the run leaves behind are removed after it."""
    if importlib.util.find_spec("rclpy") is None:
        pytest.skip("rclpy is not installed (pip install -e '.[ros]')")
    if importlib.util.find_spec("vlaskills_interfaces") is None:
        pytest.fail("ROS interfaces not built: run scripts/build_interfaces.sh")
    from vlaskills.ros.env import localhost_env, remove_shm_zombies, shm_files

    before = shm_files()
    env = dict(os.environ)
    localhost_env(env, random.randint(1, 100))
    yield env
    remove_shm_zombies(shm_files() - before)


class Publisher:
    """The camera driver process: ``publish("/head")`` sends one RGB-D frame, returns its
    stamp (ns)."""

    def __init__(self, env: dict[str, str], *prefixes: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(ASSETS / "ros_publisher.py"), *prefixes],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            cwd=Path(__file__).resolve().parents[2],
        )
        assert self.proc.stdout is not None and self.proc.stdout.readline().strip() == "ready"

    def publish(self, prefix: str) -> int:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(prefix + "\n")
        self.proc.stdin.flush()
        word, stamp = self.proc.stdout.readline().split()
        assert word == "stamp"
        return int(stamp)

    def stop(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()  # its loop ends, rclpy shuts down
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        assert self.proc.stdout is not None
        self.proc.stdout.close()


def _live_server(env: dict[str, str]) -> StdioServerParameters:
    return StdioServerParameters(
        command=sys.executable,
        args=[
            "-m",
            "vlaskills",
            "ros",
            "--localhost",
            "--mcp",
            "--node-name",
            NODE,
            "-p",
            "cameras:=[head, wrist]",
            "-p",
            "max_frame_age:=30.0",  # "recent" spans the whole test: the default takes the latest
            "-p",
            "frame_timeout:=1.0",  # a call with no frame coming gives up after 1 s
        ],
        env=env,
    )


def _payload(reply: Any) -> dict[str, Any]:
    assert reply.structured_content is not None
    assert json.loads(reply.content[0].text) == reply.structured_content
    return dict(reply.structured_content)


def test_mcp_calls_are_answered_from_frames_published_after_they_began(
    ros_env: dict[str, str],
):
    publisher = Publisher(ros_env, "/head", "/wrist")

    async def scenario() -> None:
        async with SkillClient(_live_server(ros_env)) as robot:
            client = robot.mcp
            tools = {t.name: t for t in (await client.list_tools()).tools}
            find = tools["find_object"].input_schema["properties"]
            assert find["camera"]["enum"] == ["head", "wrist"]
            assert find["fresh_frame"]["type"] == "boolean"
            assert "depth" not in find and "intrinsics" not in find  # no files: cameras only
            tokens, _ = listing_tokens(list(tools.values()))
            assert tokens <= LISTING_TOKEN_BUDGET, tokens

            # nothing published yet: a structured failure naming what is missing
            stale = _payload(await client.call_tool("find_object", {"query": "motorcycle"}))
            assert stale["ok"] is False and stale["failure"]["code"] == "STALE_INPUT"
            assert "/head/color/image_raw" in stale["failure"]["message"]
            assert stale["frame"] == {"source": "head"}
            # every hint is one an MCP planner can follow (a goal's timeout is no argument)
            assert all(h["args"].get("argument") != "timeout" for h in stale["failure"]["hints"])

            # a camera the node does not have: an MCP error, and the server keeps serving
            with pytest.raises(MCPError) as err:
                await client.call_tool("find_object", {"query": "motorcycle", "camera": "rear"})
            assert err.value.code == INVALID_PARAMS and "head" in err.value.message

            old = publisher.publish("/head")  # a frame from before the call
            await anyio.sleep(0.5)
            started = time.time_ns()
            published: list[int] = []
            replies: list[Any] = []

            async def call() -> None:  # the planner's client: Source.live(fresh=True)
                replies.append(await robot.find_object("motorcycle", Source.live(fresh=True)))

            async with anyio.create_task_group() as group:
                group.start_soon(call)
                await anyio.sleep(0.5)  # the call waits: nothing newer than it has come
                assert not replies
                published.append(publisher.publish("/head"))
            fresh = dict(replies[0].raw)
            assert fresh["ok"] is True, fresh.get("failure")
            assert fresh["result"]["target"]["label"] == MOTORCYCLE_LABEL
            frame = fresh["frame"]
            assert frame["stamp_ns"] == published[0] > started > old
            assert frame["source"] == "head" and frame["id"].startswith("head:ros:")
            assert fresh["result"]["frame"]["stamp_ns"] == published[0]

            # the default: the latest frame while it is recent (max_frame_age), no waiting
            latest = _payload(await client.call_tool("find_object", {"query": "motorcycle"}))
            assert latest["ok"] is True and latest["frame"]["stamp_ns"] == published[0]

            # the other camera, with depth: a pose in its optical frame
            for _ in range(2):  # its first frame may beat its CameraInfo to the node
                wrist = publisher.publish("/wrist")
                await anyio.sleep(0.3)
            located = _payload(
                await client.call_tool("localize_pose", {"query": "motorcycle", "camera": "wrist"})
            )
            assert located["ok"] is True, located.get("failure")
            assert located["frame"]["source"] == "wrist"
            assert located["frame"]["stamp_ns"] == wrist
            pose = located["result"]["pose"]
            assert pose["frame_id"] == "camera_color_optical_frame"
            assert 1.0 < pose["position"][2] < 6.0  # metres ahead (z forward), Middlebury

    try:
        anyio.run(scenario)
    finally:
        publisher.stop()


def _rpc(proc: subprocess.Popen[str], message: dict[str, Any]) -> dict[str, Any] | None:
    """Send one JSON-RPC line; read the answer when it is a request (it has an id)."""
    assert proc.stdin is not None and proc.stdout is not None
    proc.stdin.write(json.dumps({"jsonrpc": "2.0", **message}) + "\n")
    proc.stdin.flush()
    if "id" not in message:
        return None
    line = proc.stdout.readline()
    assert line, "the server closed stdout"
    answer: dict[str, Any] = json.loads(line)
    assert answer.get("id") == message["id"], answer
    return answer


def _idle_node(env: dict[str, str], name: str, log: Path, *transport: str) -> subprocess.Popen[str]:
    """``ros --no-autostart`` with its MCP server: unconfigured, no models load."""
    command = ["-m", "vlaskills", "ros", "--localhost", "--no-autostart", *transport]
    with log.open("w") as stderr:  # a file: a full pipe would block the node's logging
        return subprocess.Popen(
            [sys.executable, *command, "--node-name", name],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            env=env,
        )


def _stop(proc: subprocess.Popen[str], sig: int = signal.SIGINT) -> tuple[int, str]:
    """``sig``; then the exit status (the process must end by itself within 30 s) and
    what it wrote on stdout after the last answer read."""
    proc.send_signal(sig)
    try:
        status = proc.wait(30)
        return status, proc.stdout.read() if proc.stdout is not None else ""
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        for stream in (proc.stdin, proc.stdout):
            if stream is not None:
                stream.close()


def _unavailable(payload: dict[str, Any]) -> None:
    assert payload["ok"] is False and payload["failure"]["code"] == "BACKEND_UNAVAILABLE"
    assert any("lifecycle set" in h["args"].get("command", "") for h in payload["failure"]["hints"])


def test_an_inactive_node_answers_unavailable_and_a_signal_ends_the_process(
    ros_env: dict[str, str], tmp_path: Path
):
    """--no-autostart: the node stays unconfigured, MCP is up at once; a call is a
    structured BACKEND_UNAVAILABLE naming the lifecycle command, and SIGINT (stdio) or
    SIGTERM (HTTP) stops node and server with exit 0 — on stdio with nothing but
    protocol on stdout. Both servers start at once (their start-up is the slow part)."""
    http_log = tmp_path / "http.log"
    http = _idle_node(ros_env, f"{NODE}_idle_http", http_log, "--mcp-http", "--mcp-port", "0")
    stdio = _idle_node(ros_env, f"{NODE}_idle_stdio", tmp_path / "stdio.log", "--mcp")
    try:
        hello = _rpc(
            stdio,
            {
                "id": 1,
                "method": "initialize",
                "params": {
                    "protocolVersion": "2025-06-18",
                    "capabilities": {},
                    "clientInfo": {"name": "test", "version": "0"},
                },
            },
        )
        assert hello is not None and hello["result"]["serverInfo"]["name"] == "vlaskills"
        _rpc(stdio, {"method": "notifications/initialized"})
        called = _rpc(
            stdio,
            {
                "id": 2,
                "method": "tools/call",
                "params": {"name": "find_object", "arguments": {"query": "mug"}},
            },
        )
        assert called is not None
        _unavailable(called["result"]["structuredContent"])
        assert _stop(stdio) == (0, "")  # exit 0, no stray output on the protocol's stdout

        deadline = time.monotonic() + 60
        while "listening on" not in http_log.read_text() and time.monotonic() < deadline:
            assert http.poll() is None, http_log.read_text()
            time.sleep(0.2)
        url = http_log.read_text().split("listening on ")[1].split()[0]

        async def over_http() -> None:
            async with SkillClient.http(url) as robot:
                reply = await robot.find_object("mug")
                _unavailable(dict(reply.raw))

        anyio.run(over_http)
        assert _stop(http, signal.SIGTERM)[0] == 0, http_log.read_text()[-2000:]
        assert "Traceback" not in http_log.read_text()
    finally:
        for proc in (stdio, http):
            if proc.poll() is None:
                _stop(proc, signal.SIGKILL)
