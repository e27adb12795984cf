"""The scripted planner example: the replanning contract, end to end over MCP."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from vlaskills.bench.mcp import mcp_overhead_bench

pytestmark = pytest.mark.model

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "scripted_planner.py"


def _planner(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(EXAMPLE), *args], capture_output=True, text=True, timeout=180
    )


def test_the_scripted_planner_follows_recovery_hints_and_changes_object_only_when_allowed():
    """Recovery only: the astronaut photo's lone "bottle" (the shuttle) fails verification,
    the coffee photo has no bottle, and the planner reports that (exit 1). With
    --substitutes it takes the cup in view, and says that it changed object."""
    strict = _planner()
    out = strict.stdout
    assert strict.returncode == 1, out + strict.stderr
    assert "find_object('blue bottle')" in out and "verify_object('blue bottle')" in out
    assert "hint (recovery, verify_candidate)" in out and "✓ found" not in out
    assert "CHANGED OBJECT" not in out
    relaxed = _planner("--substitutes")
    out = relaxed.stdout
    assert relaxed.returncode == 0, out + relaxed.stderr
    assert "NOT_FOUND" in out and "saw " in out and "hint (substitute, change_query)" in out
    assert "CHANGED OBJECT from 'blue bottle' to 'cup'" in out and "✓ found cup" in out
    steps = [line for line in out.splitlines() if line.startswith("[")]
    assert 2 <= len(steps) <= 6  # it replanned, and it converged


@pytest.mark.slow
def test_mcp_overhead_bench_reports_medians_and_ratio():
    report = mcp_overhead_bench(repeat=2)
    print(f"\nMCP overhead (box masks, 2 runs): {report}")
    assert report["skill_ok"] is True and report["runs"] == 2 and report["segmenter"] == "box"
    assert 0 < report["direct_ms"] and 0 < report["mcp_list_tools_ms"] < report["mcp_ms"]
    assert report["ratio"] == pytest.approx(report["mcp_ms"] / report["direct_ms"], rel=1e-2)
