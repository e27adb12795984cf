"""`vlaskills serve --http`: streamable HTTP on loopback, with and without the bearer token."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import anyio
import httpx2
import pytest
from mcp import MCPError

from tests.mcp.conftest import COFFEE_CUP, TOKEN, HttpServer, iou, serve_command
from vlaskills.client import SkillClient, Source
from vlaskills.failures import FailureCode

pytestmark = pytest.mark.model

INITIALIZE = {
    "jsonrpc": "2.0",
    "id": 1,
    "method": "initialize",
    "params": {
        "protocolVersion": "2025-06-18",
        "capabilities": {},
        "clientInfo": {"name": "raw", "version": "0"},
    },
}
HEADERS = {"Accept": "application/json, text/event-stream", "Content-Type": "application/json"}


@pytest.mark.parametrize(
    ("authorization", "status"),
    [(None, 401), ("Bearer wrong-token", 401), (f"Basic {TOKEN}", 401), (f"Bearer {TOKEN}", 200)],
)
def test_http_requires_the_bearer_token(http_server: HttpServer, authorization, status):
    headers = {**HEADERS, **({"Authorization": authorization} if authorization else {})}
    response = httpx2.post(http_server.url, json=INITIALIZE, headers=headers, timeout=30)
    assert response.status_code == status, response.text
    if status == 401:
        assert response.headers["www-authenticate"].startswith("Bearer")
        assert response.json()["error"]["message"].startswith("unauthorized")


def test_http_refuses_a_foreign_host_header_on_loopback(http_server: HttpServer):
    headers = {**HEADERS, "Authorization": f"Bearer {TOKEN}", "Host": "evil.example:80"}
    response = httpx2.post(http_server.url, json=INITIALIZE, headers=headers, timeout=30)
    assert response.status_code == 421  # DNS-rebinding protection


def test_the_mcp_client_without_the_token_cannot_connect(http_server: HttpServer):
    async def scenario() -> None:
        async with SkillClient.http(http_server.url) as robot:
            await robot.capabilities()

    with pytest.raises(MCPError, match="unauthorized: missing bearer token"):
        anyio.run(scenario)


def test_http_with_the_token_finds_the_cup_on_the_camera_and_replans(
    http_server: HttpServer, samples: Path
):
    async def scenario() -> None:
        async with SkillClient.http(http_server.url, token=TOKEN) as robot:
            found = await robot.find_object("coffee cup")  # no image: the server's camera
            assert found.ok and found.target is not None
            assert iou(list(found.target["bbox"]), COFFEE_CUP) >= 0.5
            assert found.frame["source"] == "camera" and found.frame["id"].startswith("camera:0")

            miss = await robot.find_object("laptop", Source.file(str(samples / "astronaut.png")))
            assert not miss.ok and miss.failure is not None
            assert miss.failure.code is FailureCode.NOT_FOUND
            # no recovery names another query: the person in view is a marked substitute
            assert miss.failure.seen() and miss.failure.suggested_queries() == []
            substitutes = miss.failure.suggested_queries(substitutes=True)
            assert substitutes[0] == "person"
            assert [h.args["query"] for h in miss.failure.substitutes()] == substitutes
            # every query a hint suggests is something the robot saw
            seen = {c["label"] for c in miss.failure.seen()}
            assert set(substitutes) <= seen and "laptop" not in seen
            retry = await robot.find_object(  # a planner that chose another object knowingly
                substitutes[0], Source.file(str(samples / "astronaut.png"))
            )
            assert retry.ok and retry.target is not None and retry.target["label"] == "person"

    anyio.run(scenario)


def test_loopback_without_a_token_is_allowed(camera_dir: Path):
    server = HttpServer("--camera", str(camera_dir))
    try:

        async def scenario() -> None:
            async with SkillClient.http(server.url) as robot:
                caps = await robot.capabilities()
                assert caps["frame_sources"]["cameras"][0]["frames"] == 1

        anyio.run(scenario)
    finally:
        server.stop()


def test_listening_beyond_loopback_without_a_token_is_refused():
    proc = subprocess.run(
        [*serve_command(), "--http", "--host", "0.0.0.0", "--port", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        env={k: v for k, v in os.environ.items() if k != "VLASKILLS_MCP_TOKEN"},
    )
    assert proc.returncode == 2
    assert "token is required" in proc.stderr and "listening on" not in proc.stderr


def test_a_malformed_call_reaches_the_planner_as_an_mcp_error(http_server: HttpServer):
    async def scenario() -> None:
        async with SkillClient.http(http_server.url, token=TOKEN) as robot:
            await robot.find_object("cup", settings=["pose.min_points=ten"])

    with pytest.raises(MCPError, match="expected an integer") as err:
        anyio.run(scenario)
    assert err.value.code == -32602 and err.value.data["code"] == "INVALID_INPUT"
