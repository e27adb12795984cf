"""`vlaskills serve` over stdio, driven by the official MCP client in a real subprocess."""

from __future__ import annotations

import json
import time
from pathlib import Path

import anyio
import pytest
from mcp import Client, MCPError

from tests.mcp.conftest import COFFEE_CUP, iou, stdio_params
from vlaskills.mcp.tools import build_tools
from vlaskills.mcp.trees import TreeBook
from vlaskills.serving import CONTRACT_VERSION

pytestmark = pytest.mark.model

# hand label 6 (the motorcycle) of the native 741x500 Middlebury frame, scaled to 640x480
MOTORCYCLE = [93 * 640 / 741, 15 * 480 / 500, 683 * 640 / 741, 450 * 480 / 500]

INVALID_PARAMS = -32602


def test_stdio_lists_generated_tools_and_finds_the_coffee_cup(samples: Path, perception):
    async def scenario() -> None:
        async with Client(stdio_params("--image-root", str(samples))) as client:
            listed = {t.name: t for t in (await client.list_tools()).tools}
            labels = perception.detector.vocabulary
            expected = build_tools([], TreeBook().names, labels=labels)
            assert list(listed) == list(expected)
            for name, tool in expected.items():
                assert listed[name].input_schema == tool.input_schema
                assert listed[name].output_schema == tool.output_schema
                assert listed[name].description == tool.description
                assert listed[name].annotations is not None
                assert listed[name].annotations.read_only_hint is True

            found = await client.call_tool(
                "find_object", {"query": "coffee cup", "image": str(samples / "coffee.png")}
            )
            payload = found.structured_content
            assert found.is_error is False and payload["ok"] is True
            assert json.loads(found.content[0].text) == payload  # text for text-only hosts
            target = payload["result"]["target"]
            assert target["label"] == "cup" and iou(target["bbox"], COFFEE_CUP) >= 0.5
            assert {"bbox", "score", "label", "query", "mask_area", "mask_centroid"} <= set(target)
            assert payload["frame"]["id"] == f"file:{samples / 'coffee.png'}"
            assert payload["frame"]["stamp"] > 0 and "model" in payload["timing_ms"]
            assert payload["contract_version"] == CONTRACT_VERSION

            missing = await client.call_tool(
                "find_object", {"query": "laptop", "image": str(samples / "astronaut.png")}
            )
            failure = missing.structured_content["failure"]
            assert missing.is_error is False and missing.structured_content["ok"] is False
            assert failure["code"] == "NOT_FOUND" and failure["hints"]
            seen = [c["label"] for c in failure["evidence"]["candidates"]]
            assert seen[0] == "person" and "laptop" not in seen

            caps = (await client.call_tool("capabilities", {})).structured_content
            assert caps["contract_version"] == CONTRACT_VERSION
            labels = caps["vocabulary"]["labels"]
            assert caps["vocabulary"]["open"] is False and "cup" in labels
            assert "Coffee cup" not in labels and "Mug" not in labels  # harmonised: one cup
            assert caps["backends"]["detector"]["selected"] == "fusion"
            assert {"nanodet_coco", "ssd_mobilenetv2_oidv4"} <= {m["name"] for m in caps["models"]}
            assert caps["latency"]["find_object"]["median_ms"] > 0
            assert {m["license"] for m in caps["models"]} and "NOT_FOUND" in caps["failure_codes"]
            resource = await client.read_resource("vlaskills://capabilities")
            assert json.loads(resource.contents[0].text)["vocabulary"] == caps["vocabulary"]

    anyio.run(scenario)


def _bad_calls(samples: Path) -> list[tuple[str, dict, str]]:
    coffee = str(samples / "coffee.png")
    return [
        ("find_object", {"query": 42, "image": coffee}, "expected string"),
        ("find_object", {"image": coffee}, "'query' is a required property"),
        ("find_object", {"query": "cup", "image": str(samples / "missing.png")}, "is absent"),
        ("find_object", {"query": "cup", "image": "x" * 1_000_000}, "at most 4096"),
        ("find_object", {"query": "cup " * 100_000, "image": coffee}, "at most 300"),
        ("find_object", {"query": "cup", "image": coffee, "zoom": 2}, "unknown argument 'zoom'"),
        ("teleport", {"where": "kitchen"}, "unknown tool 'teleport'"),
        ("verify_object", {"description": "red cup", "box": [1, 2], "image": coffee}, "box"),
        ("find_object", {"query": "cup", "set": ["model_cache=/tmp"]}, "cannot be changed"),
        ("find_object", {"query": "cup"}, "no frame: pass image"),
    ]


def test_stdio_malformed_calls_are_mcp_errors_and_the_server_keeps_serving(samples: Path):
    coffee = str(samples / "coffee.png")
    calls = _bad_calls(samples)

    async def scenario() -> None:
        # the handshake era that today's desktop hosts speak
        async with Client(stdio_params("--image-root", str(samples)), mode="legacy") as client:
            for tool, arguments, message in calls:
                with pytest.raises(MCPError) as err:
                    await client.call_tool(tool, arguments)
                assert err.value.code == INVALID_PARAMS, (tool, err.value.message)
                assert message in err.value.message, err.value.message
                assert len(err.value.message) < 500  # huge values are not echoed
                assert err.value.data["code"] in ("INVALID_INPUT", "NO_CAMERA_INFO")
            after = await client.call_tool("find_object", {"query": "cup", "image": coffee})
            assert after.structured_content["ok"] is True

    anyio.run(scenario)


def test_stdio_localize_without_depth_is_a_failure_not_an_error(samples: Path):
    async def scenario() -> None:
        async with Client(stdio_params("--image-root", str(samples))) as client:
            reply = await client.call_tool(
                "localize_pose", {"query": "cup", "image": str(samples / "coffee.png")}
            )
            assert reply.structured_content["failure"]["code"] == "NO_DEPTH"
            rgbd = await client.call_tool(
                "localize_pose",
                {
                    "query": "motorcycle",
                    "image": str(samples / "motorcycle.png"),
                    "depth": str(samples / "motorcycle_depth.png"),
                    "intrinsics": [
                        float(v) for v in (samples / "intrinsics.txt").read_text().split(",")
                    ],
                },
            )
            payload = rgbd.structured_content
            assert payload["ok"] is True, payload
            target = payload["result"]["target"]
            assert target["label"] == "motorcycle" and iou(target["bbox"], MOTORCYCLE) >= 0.7
            assert 1.0 < payload["result"]["pose"]["position"][2] < 5.0
            assert payload["frame"]["depth"] is True

    anyio.run(scenario)


def test_a_slow_call_is_cancelled_and_a_stuck_one_times_out(slow_site: Path, samples: Path):
    coffee = str(samples / "coffee.png")
    log = slow_site / "steps.log"
    env = {"PYTHONPATH": str(slow_site), "SLOW_PLUGIN_LOG": str(log)}
    params = stdio_params(
        "--image-root", str(samples),
        "--set", "detector.backend=slow", "--set", "segmenter.backend=box",
        "--call-timeout", "3", "--no-warmup",  # a warm-up would run the slow detector
        env=env,
    )  # fmt: skip

    async def scenario() -> None:
        async with Client(params) as client:
            with anyio.move_on_after(1.0) as scope:  # the client gives up: notifications/cancelled
                await client.call_tool("find_object", {"query": "thing", "image": coffee})
            assert scope.cancelled_caught
            start = time.monotonic()
            while not log.exists() and time.monotonic() - start < 5:
                await anyio.sleep(0.05)
            assert log.exists(), "the cancelled run did not stop: the detector kept sleeping"
            assert int(log.read_text().split()[0]) < 40  # stopped within ~1 s of 30 s

            start = time.monotonic()
            timed_out = await client.call_tool("find_object", {"query": "thing", "image": coffee})
            assert timed_out.structured_content["failure"]["code"] == "TIMEOUT"
            assert 2.5 < time.monotonic() - start < 10

            start = time.monotonic()  # the server is free again at once
            ssd = ["detector.backend=mobilenet_ssd"]
            reply = await client.call_tool(
                "find_object", {"query": "cup", "image": coffee, "set": ssd}
            )
            assert reply.structured_content["ok"] is True
            assert time.monotonic() - start < 15
            assert len(log.read_text().split()) == 2  # the timed-out run stopped too

    anyio.run(scenario)


def test_run_tree_runs_a_spec_by_name_in_the_server(samples: Path):
    async def scenario() -> None:
        async with Client(stdio_params("--image-root", str(samples))) as client:
            reply = await client.call_tool(
                "run_tree",
                {
                    "tree": "find_and_localize",
                    "query": "motorcycle",
                    "image": str(samples / "motorcycle.png"),
                    "depth": str(samples / "motorcycle_depth.png"),
                    "intrinsics": [
                        float(v) for v in (samples / "intrinsics.txt").read_text().split(",")
                    ],
                },
            )
            payload = reply.structured_content
            assert payload["ok"] is True, payload
            assert payload["result"]["status"] == "SUCCESS"
            outputs = payload["result"]["outputs"]
            assert 1.0 < outputs["localization"]["pose"]["position"][2] < 5.0
            assert payload["result"]["candidates"][0]["label"] == "motorcycle"
            target = outputs["localization"]["target"]
            assert target["label"] == "motorcycle" and iou(target["bbox"], MOTORCYCLE) >= 0.7
            with pytest.raises(MCPError, match="expected one of"):
                await client.call_tool("run_tree", {"tree": "/etc/passwd", "query": "cup"})

    anyio.run(scenario)
