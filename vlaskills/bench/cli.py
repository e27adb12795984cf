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
    """The whole report: the pipeline's sections, the Middlebury default find and the
    chain (:mod:`.chain`), and ``mcp``, ``faces`` (:mod:`.faces`) and ``concurrency``
    (:mod:`.concurrency`) unless ``--no-mcp``."""
    report = run_bench(
        perception,
        repeat=args.repeat,
        image=args.image,
        overrides=args.overrides,
        config_file=args.config,
    )
    from .chain import chain_bench, middlebury_find_bench

    report["middlebury_default_find"] = middlebury_find_bench(perception, args.repeat)
    report["chain"] = chain_bench(perception, max(3, args.repeat // 5))
    if not args.no_mcp:
        from .concurrency import concurrency_bench
        from .faces import faces_bench
        from .mcp import mcp_overhead_bench

        report["mcp"] = mcp_overhead_bench(max(10, args.repeat // 2), args.config, args.overrides)
        report["faces"] = faces_bench(max(3, args.repeat // 3), args.config, args.overrides)
        report["concurrency"] = concurrency_bench(
            max(2, args.repeat // 6), config_file=args.config, overrides=args.overrides
        )
        from .warm import warm_section  # cold CLI vs floor, first vs later calls, RSS

        report["warm"] = warm_section(args)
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
    from .chain import format_chain

    print("\n".join(format_chain(report)))
    if "faces" in report:
        from .faces import format_faces

        print("\n".join(format_faces(report["faces"])))
    if "concurrency" in report:
        from .concurrency import format_concurrency

        print("\n".join(format_concurrency(report["concurrency"])))
    return 0
