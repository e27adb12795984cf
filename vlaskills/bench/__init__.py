"""Benchmark tooling behind ``vlaskills bench``: latency per stage on real frames.

Modules (one report section each): :mod:`.pipeline` (stages, ratios, the report),
:mod:`.middlebury` (the Middlebury RGB-D frame), :mod:`.signature` (the ONNX
backends on synthetic signature graphs), :mod:`.mcp` (an MCP round trip against
the direct call), :mod:`.ros` (the ROS 2 node on loopback), :mod:`.chain` (the
default find over the Middlebury eval queries; find → verify → localize → grasp on one
frame), :mod:`.faces` (that find through MCP and a ROS action, over the direct call),
:mod:`.concurrency` (four MCP clients at once over HTTP), :mod:`.measure` (timing
helpers) and :mod:`.cli` (the command). Nothing in the skills, the
perception core, the plugins or the faces imports this package; it imports them.
"""

from __future__ import annotations

from .middlebury import format_middlebury, middlebury_bench
from .pipeline import format_report, run_bench

__all__ = ["format_middlebury", "format_report", "middlebury_bench", "run_bench"]
