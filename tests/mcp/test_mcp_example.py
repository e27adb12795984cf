"""The scripted planner example: the replanning contract, end to end over MCP."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from vlaskills.bench.mcp import mcp_overhead_bench

pytestmark = pytest.mark.model

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "scripted_planner.py"


def test_the_scripted_planner_follows_hints_until_it_finds_something():
    proc = subprocess.run(
        [sys.executable, str(EXAMPLE)], capture_output=True, text=True, timeout=180
    )
    out = proc.stdout
    assert proc.returncode == 0, out + proc.stderr
    assert "find_object('blue bottle')" in out
    assert "NOT_FOUND" in out and "saw " in out and "hint: try query" in out
    assert "→ " in out and "✓ found" in out
    steps = [line for line in out.splitlines() if line.startswith("[")]
    assert 2 <= len(steps) <= 6  # it replanned, and it converged


@pytest.mark.slow
def test_mcp_overhead_bench_reports_medians_and_ratio():
    report = mcp_overhead_bench(repeat=2)
    print(f"\nMCP overhead (box masks, 2 runs): {report}")
    assert report["skill_ok"] is True and report["runs"] == 2 and report["segmenter"] == "box"
    assert 0 < report["direct_ms"] and 0 < report["mcp_list_tools_ms"] < report["mcp_ms"]
    assert report["ratio"] == pytest.approx(report["mcp_ms"] / report["direct_ms"], rel=1e-2)
