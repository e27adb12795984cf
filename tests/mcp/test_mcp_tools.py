"""Tool schemas generated from the skill table, argument checks, the token budget."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from vlaskills.client import Reply
from vlaskills.failures import FailureCode, InputError, UsageError
from vlaskills.mcp.service import SkillService, ToolCallError
from vlaskills.mcp.tools import (
    LISTING_TOKEN_BUDGET,
    ArgumentError,
    build_tools,
    check_arguments,
    token_estimate,
)
from vlaskills.skills.registry import SKILLS, args_schema
from vlaskills.types import Frame


def test_every_skill_is_a_tool_whose_schema_is_its_args_dataclass():
    tools = build_tools(["camera"], ["grasp_object"])
    assert list(tools) == [*SKILLS, "run_tree", "capabilities"]
    for name, spec in SKILLS.items():
        schema = tools[name].input_schema
        Draft202012Validator.check_schema(schema)
        own = args_schema(spec.args)
        assert {k: schema["properties"][k] for k in own["properties"]} == own["properties"]
        assert schema["required"] == own["required"] and schema["additionalProperties"] is False
        assert {"image", "camera", "set"} <= set(schema["properties"])
        Draft202012Validator.check_schema(tools[name].output_schema)
        assert "Fails: " in tools[name].description  # the codes it returns, what to do
    assert "depth" in tools["localize_pose"].input_schema["properties"]
    assert "depth" not in tools["verify_object"].input_schema["properties"]
    assert tools["run_tree"].input_schema["properties"]["tree"]["enum"] == ["grasp_object"]


def test_without_cameras_or_trees_the_schema_says_so():
    tools = build_tools()
    assert "run_tree" not in tools
    assert "camera" not in tools["find_object"].input_schema["properties"]


@pytest.mark.parametrize("files", [True, False])
def test_tool_descriptions_and_schemas_stay_under_the_token_budget(files: bool):
    # the real server's listing is measured over a client in test_mcp_tool_listing.py
    tools = build_tools(
        ["camera"], ["find_and_localize", "grasp_object"], files=files, live=not files
    )
    estimate = token_estimate(tools)
    report = json.dumps({k: v["tokens"] for k, v in estimate["tools"].items()})
    print(f"\nMCP tools: {estimate['tokens']} tokens ({estimate['chars']} chars): {report}")
    assert estimate["tokens"] <= LISTING_TOKEN_BUDGET, report
    assert all(t["tokens"] < 450 for t in estimate["tools"].values()), report


@pytest.mark.parametrize(
    ("tool", "arguments", "message"),
    [
        ("find_object", {"query": 3}, "argument 'query': expected string, got int"),
        ("find_object", {}, "'query' is a required property"),
        ("find_object", {"query": "cup", "colour": "red"}, "unknown argument 'colour'"),
        ("find_object", {"query": "x" * 10_000}, "has 10000 characters; at most 300"),
        ("find_object", {"query": "cup", "image": "/" * 5000}, "at most 4096"),
        ("find_object", {"query": "   "}, "argument 'query' is empty"),
        ("localize_pose", {"query": "cup", "intrinsics": [1, 2]}, "expected 4 items, got 2"),
        ("localize_pose", {"query": "cup", "intrinsics": "1,2,3,4"}, "expected array, got str"),
        ("find_object", {"query": "cup", "camera": "rear"}, "expected one of ['camera']"),
        ("find_object", {"query": "cup", "set": "detection.nms_iou=0.3"}, "expected array"),
        ("find_object", {"query": "cup", "set": ["model_cache=/tmp"]}, "cannot be changed"),
        ("find_object", {"query": "cup", "set": ["detector.x.model=/a"]}, "cannot be changed"),
        ("find_object", {"query": "cup", "set": ["detection.nms_iou"]}, "expected key=value"),
        ("verify_object", {"description": "red cup", "box": ["a"]}, "expected number, got str"),
        ("propose_grasp", {"query": "cup", "max_opening": "wide"}, "expected number, got str"),
    ],
)
def test_malformed_arguments_are_refused_with_the_argument_named(tool, arguments, message):
    tools = build_tools(["camera"], ["grasp_object"])
    with pytest.raises(ArgumentError) as err:
        check_arguments(tools[tool], arguments)
    assert message in err.value.message
    assert len(err.value.message) < 400  # a huge value is never echoed back


def test_one_usage_error_class_behind_the_old_names():
    # a malformed call is the same exception at every face: exit 2 on a command line,
    # MCP error -32602 with data {code, hints} here
    assert ToolCallError is ArgumentError is UsageError
    err = UsageError("argument 'box': expected 4 items", hints=("pass [x1, y1, x2, y2]",))
    assert err.data() == {"code": "INVALID_INPUT", "hints": [err.hints[0].to_json()]}


@pytest.mark.parametrize(
    "arguments",
    [
        {"query": "cup"},
        {"query": "cup", "image": "a.png", "set": ["detection.score_threshold=0.2"]},
        {"query": "cup", "set": ["segmenter.backend=box", "verifier.backend=color"]},
        {"query": "cup", "depth": "d.png", "intrinsics": [500, 500, 320, 240], "depth_scale": 1},
    ],
)
def test_well_formed_arguments_pass(arguments):
    assert check_arguments(build_tools(["camera"])["find_object"], arguments) == arguments


@pytest.mark.model
def test_service_answers_in_the_design_shape_and_refuses_misuse(perception, samples: Path):
    service = SkillService(perception, image_root=samples)
    args = service.check(
        "find_object", {"query": "laptop", "image": str(samples / "astronaut.png")}
    )
    payload = service.call("find_object", args)
    reply = Reply.from_json(payload)
    assert reply.ok is False and reply.failure is not None
    assert reply.failure.code is FailureCode.NOT_FOUND
    # the person in view is another object: a substitute, never a recovery query
    assert reply.failure.suggested_queries() == []
    assert "person" in reply.failure.suggested_queries(substitutes=True)
    assert all(h.args["query"] != "laptop" for h in reply.failure.substitutes())
    assert {"label", "score", "bbox"} <= set(reply.failure.seen()[0])
    assert reply.frame["id"] == f"file:{samples / 'astronaut.png'}" and reply.frame["stamp"] > 0
    with pytest.raises(ToolCallError, match="is absent or not a readable file"):
        service.call("find_object", {"query": "cup", "image": str(samples / "nope.png")})
    with pytest.raises(ToolCallError, match="unknown tool 'grab'"):
        service.check("grab", {})


class StaleCamera:
    """A FrameSource whose newest frame is too old (what the ROS source raises then)."""

    name = "robot"

    def latest(self) -> Frame:
        raise InputError(
            "the newest frame is 3.2 s old", ("check the camera driver",), FailureCode.STALE_INPUT
        )

    def describe(self) -> dict[str, str]:
        return {"name": self.name, "kind": "test"}


def test_a_camera_without_a_fresh_frame_is_a_failure_not_an_error(perception):
    service = SkillService(perception, {"robot": StaleCamera()})
    assert "robot" in service.tools["find_object"].input_schema["properties"]["camera"]["enum"]
    payload = service.call("find_object", service.check("find_object", {"query": "cup"}))
    assert payload["ok"] is False and payload["frame"] == {"source": "robot"}
    assert payload["failure"]["code"] == "STALE_INPUT" and payload["failure"]["hints"]
