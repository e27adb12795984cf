"""The output schema of every MCP tool (``Tool.outputSchema``): what a result looks like.

Each skill tool answers with the envelope of :func:`vlaskills.serving.envelope`
(``{ok, skill, result | failure, timing_ms, frame, contract_version}``); the schema
names the parts a planner reads (the target's label, score, box and pose; a
verification's verdict; a grasp's poses) and leaves the rest open
(``additionalProperties`` is never false), so a richer answer stays valid. MCP clients
validate structured content against these schemas (the official SDK does, on every
call), so they must accept every answer a tool gives: successes, failures, timeouts.
Kept short: the whole listing has a token budget (:mod:`vlaskills.mcp.tools`).
"""

from __future__ import annotations

from typing import Any

__all__ = ["CAPABILITIES_OUTPUT", "output_schema"]

_OBJECT = {"type": "object"}  # failure and frame: the server's instructions describe them
# each result's shape in a line: typed to the level a planner branches on, the rest said
_RESULTS = {
    "find_object": "target {label, score, bbox, pose {position, orientation}}, candidates",
    "ground_query": "target {label, score, bbox, pose}, grounding (how it was resolved)",
    "localize_pose": "target, pose {position, orientation, extents, frame_id}, pose_in_base",
    "verify_object": "target, verification {passed, probability, margin, scores}",
    "propose_grasp": "target, pose, grasp {pose, pre_grasp, approach, width}, grasp_in_base",
    "run_tree": "status, outputs {step: its result}, feedback",
}

CAPABILITIES_OUTPUT: dict[str, Any] = {
    "type": "object",
    "properties": {
        "vocabulary": {"type": "object", "description": "open, labels"},
        "frame_sources": {"type": "object"},
    },
}


def output_schema(tool: str) -> dict[str, Any]:
    """The output schema of ``tool`` (a skill, ``run_tree`` or ``capabilities``)."""
    if tool == "capabilities":
        return CAPABILITIES_OUTPUT
    return {
        "type": "object",
        "properties": {
            "ok": {"type": "boolean"},
            "result": {"type": "object", "description": _RESULTS[tool]},
            "failure": _OBJECT,
            "frame": _OBJECT,
        },
        "required": ["ok", "skill"],
    }
