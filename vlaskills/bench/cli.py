"""``vlaskills bench [--json]``: run the benchmark and print its report.

With ``--json`` one envelope goes to stdout, ``{"ok": true, "skill": "bench",
"result": REPORT, ...}`` (:func:`vlaskills.jsonio.envelope`, as every other
command's); without it, the text report.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from ..jsonio import envelope
from .pipeline import format_report, run_bench

__all__ = ["bench_envelope", "bench_report", "run_command"]


def bench_report(args: argparse.Namespace, perception: Any) -> dict[str, Any]:
    """The whole report: the pipeline's sections, and ``mcp`` unless ``--no-mcp``."""
    report = run_bench(
        perception,
        repeat=args.repeat,
        image=args.image,
        overrides=args.overrides,
        config_file=args.config,
    )
    if not args.no_mcp:
        from .mcp import mcp_overhead_bench

        report["mcp"] = mcp_overhead_bench(max(10, args.repeat // 2), args.config, args.overrides)
    return report


def bench_envelope(report: dict[str, Any]) -> dict[str, Any]:
    """The JSON answer of ``vlaskills bench --json``: the report as a success's result."""
    return envelope("bench", result=report)


def run_command(args: argparse.Namespace, perception: Any) -> int:
    """Print the report (the JSON envelope with ``--json``); exit status 0."""
    report = bench_report(args, perception)
    if args.json:
        print(json.dumps(bench_envelope(report)))
        return 0
    print(format_report(report))
    if "mcp" in report:
        from .mcp import format_overhead

        print(format_overhead(report["mcp"]))
    return 0
