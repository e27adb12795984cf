"""MCP file access is confined, bad input is -32602 INVALID_INPUT, and nothing long is echoed.

Real `vlaskills serve` subprocesses and the official MCP client (issue 11, items 7, 11, 12):

- started without --image-root or --allow-any-path the server reads no files, serves its
  cameras, and says so on stderr at start-up;
- with --image-root, paths resolve (symlinks too) and must stay inside the root; absent and
  unreadable files share one error text; errors quote what the client sent, never the
  resolved path, and at most 200 characters of any value;
- a 4,096-character path, a NUL in a path, a symlink loop, 10**400 in intrinsics, a box
  [0, 0, 1e300, 1e300] and a 100,000-number box are usage errors with short messages.
"""

from __future__ import annotations

import os
from pathlib import Path

import anyio
import pytest
from mcp import Client, MCPError

from tests.mcp.conftest import HttpServer, stdio_params
from vlaskills.client import SkillClient

pytestmark = pytest.mark.model

INVALID_PARAMS = -32602


@pytest.fixture(scope="module")
def root(samples: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An image root: the coffee photo, a symlink out of the root, a loop, special files."""
    folder = tmp_path_factory.mktemp("root")
    (folder / "coffee.png").write_bytes((samples / "coffee.png").read_bytes())
    (folder / "inner.png").symlink_to(folder / "coffee.png")  # stays inside: fine
    (folder / "escape.png").symlink_to(samples / "astronaut.png")  # leaves the root
    (folder / "passwd.png").symlink_to("/etc/passwd")
    (folder / "loop_a.png").symlink_to(folder / "loop_b.png")
    (folder / "loop_b.png").symlink_to(folder / "loop_a.png")
    (folder / "folder.png").mkdir()
    os.mkfifo(folder / "fifo.png")
    return folder


async def _error(client: Client, tool: str, arguments: dict) -> MCPError:
    with pytest.raises(MCPError) as info:
        await client.call_tool(tool, arguments)
    error = info.value
    assert error.code == INVALID_PARAMS, (tool, error.message)
    assert error.data["code"] == "INVALID_INPUT", error.data
    assert "internal error" not in error.message
    assert len(error.message) <= 600 and all(
        len(h["text"]) <= 600 and h["action"] for h in error.data["hints"]
    )
    return error


def test_the_image_root_confines_reads_and_answers_one_text(root: Path, samples: Path):
    coffee = {"query": "cup"}

    async def scenario() -> None:
        async with Client(stdio_params("--image-root", str(root))) as client:
            found = await client.call_tool("find_object", {**coffee, "image": "coffee.png"})
            assert found.structured_content["ok"] is True
            caps = (await client.call_tool("capabilities", {})).structured_content
            assert caps["frame_sources"]["file_access"] == "image_root"
            assert str(root) not in str(caps)  # the root's location is not disclosed
            inner = await client.call_tool("find_object", {**coffee, "image": "inner.png"})
            assert inner.structured_content["ok"] is True  # a symlink inside the root

            outside = [
                str(samples / "astronaut.png"),  # an existing file outside
                "../" + samples.name + "/astronaut.png",
                "escape.png",  # a symlink that leaves the root
                "passwd.png",
                "/etc/passwd",
                "/proc/self/environ",
            ]
            for path in outside:
                error = await _error(client, "find_object", {**coffee, "image": path})
                assert "outside the server's image root" in error.message, error.message
                assert str(samples) not in error.message.replace(path, "")  # nothing resolved
                assert "/etc/passwd" not in error.message.replace(path, "")

            # absent, a directory, a FIFO, a symlink loop, a 4,096-character name: one text
            unusable = ["nope.png", "folder.png", "fifo.png", "loop_a.png", "a" * 4096]
            texts = set()
            for path in unusable:
                error = await _error(client, "find_object", {**coffee, "image": path})
                assert "is absent or not a readable file" in error.message, error.message
                assert str(root) not in error.message  # the resolved path is never echoed
                shown = path if len(path) <= 200 else path[:200] + "…"
                texts.add(error.message.replace(shown, "<path>"))
            assert len(texts) == 1, texts  # no existence oracle
            assert len(error.message) < 300  # the 4,096-character path is cut at 200

            error = await _error(client, "find_object", {**coffee, "image": "coffee\x00.png"})
            assert "NUL" in error.message

            # the depth file is confined the same way
            error = await _error(
                client,
                "find_object",
                {
                    **coffee,
                    "image": "coffee.png",
                    "depth": str(samples / "motorcycle_depth.npy"),
                    "intrinsics": [500, 500, 300, 200],
                },
            )
            assert "depth path" in error.message and "outside" in error.message

            after = await client.call_tool("find_object", {**coffee, "image": "coffee.png"})
            assert after.structured_content["ok"] is True  # still serving

    anyio.run(scenario)


def test_bad_numbers_and_huge_values_are_short_usage_errors(root: Path):
    image = {"image": "coffee.png"}

    async def scenario() -> None:
        async with Client(stdio_params("--image-root", str(root))) as client:
            big = await _error(
                client, "find_object", {"query": "cup", **image, "intrinsics": [10**400, 1, 1, 1]}
            )
            assert "fx must be a finite number" in big.message and len(big.message) < 300
            for k in ([1e308, 1e308, 300, 200], [1e-300, 1e-300, 300, 200]):
                error = await _error(
                    client, "find_object", {"query": "cup", **image, "intrinsics": k}
                )
                assert "fx =" in error.message and "outside" in error.message
            for scale in (10**400, 1e308, 0, -1):
                error = await _error(
                    client,
                    "find_object",
                    {
                        "query": "cup",
                        **image,
                        "depth": "coffee.png",
                        "intrinsics": [500, 500, 300, 200],
                        "depth_scale": scale,
                    },
                )
                assert "depth_scale" in error.message and len(error.message) < 300
            box = await _error(
                client,
                "verify_object",
                {"description": "cup", **image, "box": [0, 0, 1e300, 1e300]},
            )
            assert "finite pixel coordinates" in box.message
            huge = await _error(
                client,
                "verify_object",
                {"description": "cup", **image, "box": list(range(100_000))},
            )
            assert "100000 items" in huge.message and len(huge.message) < 200
            ok = await client.call_tool(
                "verify_object", {"description": "cup", **image, "box": [178, 18, 418, 305]}
            )
            assert ok.structured_content["ok"] is True

    anyio.run(scenario)


def test_without_a_root_the_server_reads_no_files_and_says_so(samples: Path, camera_dir: Path):
    server = HttpServer("--camera", str(camera_dir))
    try:
        assert any(
            "file access: no files (started without --image-root): cameras only" in line
            for line in server.log
        ), server.log

        async def scenario() -> None:
            async with SkillClient.http(server.url) as robot:
                sources = (await robot.capabilities())["frame_sources"]
                assert sources["files"] is False and sources["file_access"] == "none"
                for path in (str(samples / "coffee.png"), "~/.bashrc", "/proc/self/environ"):
                    error = await _error(robot.mcp, "find_object", {"query": "cup", "image": path})
                    assert "reads no image files" in error.message
                    assert "/root" not in error.message and "environ" not in error.message
                found = await robot.find_object("coffee cup")  # the camera still serves
                assert found.ok

        anyio.run(scenario)
    finally:
        server.stop()


def test_the_explicit_opt_out_reads_any_path(samples: Path):
    async def scenario() -> None:
        async with Client(stdio_params("--allow-any-path")) as client:
            found = await client.call_tool(
                "find_object", {"query": "cup", "image": str(samples / "coffee.png")}
            )
            assert found.structured_content["ok"] is True
            error = await _error(
                client, "find_object", {"query": "cup", "image": str(samples / "nope.png")}
            )
            assert "is absent or not a readable file" in error.message

    anyio.run(scenario)
