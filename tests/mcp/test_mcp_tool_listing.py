"""The tool listing a planner reads, measured from a real server's tools/list over the
official client: within the token budget (characters / 4) with every output schema,
descriptions that say what an LLM needs, and answers that fit their output schemas."""

from __future__ import annotations

import json
import re
from pathlib import Path

import anyio
import pytest
from jsonschema import Draft202012Validator
from mcp import Client

from tests.mcp.conftest import stdio_params
from vlaskills.failures import FailureCode
from vlaskills.mcp.tools import LISTING_TOKEN_BUDGET
from vlaskills.perception_plugins.mobilenet_ssd import OIDV4_LABELS

ROOT = Path(__file__).resolve().parents[2]

# the codes a tool answers with itself; the ones every tool may give are in the instructions
OWN_CODES = {
    "find_object": {"NOT_FOUND", "AMBIGUOUS", "LOW_CONFIDENCE"},
    "ground_query": {"NOT_FOUND", "AMBIGUOUS"},
    "localize_pose": {"NO_DEPTH", "DEPTH_INVALID", "NO_CAMERA_INFO", "OUT_OF_RANGE"},
    "verify_object": {"VERIFICATION_FAILED", "NOT_FOUND"},
    "propose_grasp": {"GRASP_INFEASIBLE", "OUT_OF_RANGE", "NO_DEPTH"},
}
COMMON_CODES = {"STALE_INPUT", "TIMEOUT", "BACKEND_UNAVAILABLE", "BACKEND_ERROR", "CANCELLED"}


def listing_tokens(tools: list) -> tuple[int, str]:
    """The project's estimate of what the listing costs: its compact JSON's chars / 4."""
    text = json.dumps(
        [t.model_dump(mode="json", by_alias=True, exclude_none=True) for t in tools],
        separators=(",", ":"),
        ensure_ascii=False,
    )
    return round(len(text) / 4), text


def test_the_served_listing_fits_the_budget_and_speaks_to_a_planner(
    samples: Path, camera_dir: Path
):
    # the largest listing `serve` offers: files, a camera and the tree runner
    args = ("--image-root", str(samples), "--camera", str(camera_dir), "--no-warmup")

    async def scenario() -> None:
        async with Client(stdio_params(*args)) as client:
            tools = (await client.list_tools()).tools
            tokens, text = listing_tokens(tools)
            print(f"\nMCP tools/list: {tokens} tokens ({len(text)} chars), {len(tools)} tools")
            assert tokens <= LISTING_TOKEN_BUDGET, tokens
            by_name = {t.name: t for t in tools}
            assert set(by_name) >= {*OWN_CODES, "capabilities", "run_tree"}
            for tool in tools:
                assert tool.output_schema is not None, tool.name
                Draft202012Validator.check_schema(tool.output_schema)
            for name, codes in OWN_CODES.items():
                described = by_name[name].description or ""
                assert codes <= set(re.findall(r"[A-Z][A-Z_]{4,}", described)), name
            find = by_name["find_object"].description or ""
            # the vocabulary: its size and where the full list is, never the list itself
            assert "capabilities" in find and "ground_query" in find and "REP-103" in find
            assert "toothbrush" not in text and "hair drier" not in text
            instructions = client.instructions or ""
            assert COMMON_CODES <= set(re.findall(r"[A-Z][A-Z_]{4,}", instructions))
            assert "x right, y down, z forward" in instructions

    anyio.run(scenario)


@pytest.mark.model
def test_answers_fit_their_output_schemas(samples: Path, camera_dir: Path):
    """The official client validates structured content against the output schema on
    every call: successes, misses and the capabilities object all pass it."""
    image = {"image": str(samples / "coffee.png")}
    rgbd = {
        "image": str(samples / "motorcycle.png"),
        "depth": str(samples / "motorcycle_depth.npy"),
        "intrinsics": [float(v) for v in (samples / "intrinsics.txt").read_text().split(",")],
    }
    calls = [
        ("find_object", {"query": "cup", **image}, True),
        ("find_object", {"query": "laptop", **image}, False),
        ("ground_query", {"query": "the largest cup", **image}, None),
        ("verify_object", {"description": "white cup", **image}, None),
        ("localize_pose", {"query": "cup", **image}, False),  # NO_DEPTH
        ("localize_pose", {"query": "motorcycle", **rgbd}, True),
        ("propose_grasp", {"query": "bottle", **rgbd}, None),
        ("find_object", {"query": "cup"}, True),  # the camera
    ]

    async def scenario() -> None:
        args = ("--image-root", str(samples), "--camera", str(camera_dir), "--no-warmup")
        async with Client(stdio_params(*args)) as client:
            await client.list_tools()  # the client keeps the output schemas it validates
            for tool, arguments, ok in calls:
                reply = await client.call_tool(tool, arguments)
                payload = reply.structured_content
                assert payload is not None and payload["skill"] == tool
                if ok is not None:
                    assert payload["ok"] is ok, (tool, payload.get("failure"))
                if not payload["ok"]:
                    assert FailureCode(payload["failure"]["code"])
            caps = (await client.call_tool("capabilities", {})).structured_content
            assert caps is not None and caps["vocabulary"]["open"] is False

    anyio.run(scenario)


def test_the_docs_state_the_detector_class_count_the_code_has():
    # index 0 of the SSD's label map is background: the model knows one class fewer
    classes = len(OIDV4_LABELS) - 1
    assert OIDV4_LABELS[0] == "???" and classes == 23  # the label map names background ???
    for doc in ("README.md", "docs/detectors.md"):
        stated = re.findall(r"(\d+) Open Images classes", (ROOT / doc).read_text())
        assert stated and {int(n) for n in stated} == {classes}, (doc, stated)
