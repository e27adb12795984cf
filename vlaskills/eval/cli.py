"""``vlaskills eval DATASET``: measure accuracy on a labelled dataset (docs/eval.md).

Wired into :mod:`vlaskills.cli` with :func:`add_parser` and :func:`run_command`.
Importing this module is cheap; the evaluation imports its modules when it runs.

Exit status: 0 when the evaluation ran and met the dataset's thresholds (or it
has none), 1 when a threshold check failed, 2 for a usage error. With ``--json``
one object goes to stdout: ``{"ok": true, "skill": "eval", "result": SUMMARY}``,
where SUMMARY["passed"] says whether the thresholds held.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from ..hints import Hint

__all__ = ["add_parser", "evaluate", "run_command"]

log = logging.getLogger("vlaskills.eval")


def add_parser(
    subparsers: Any, common: Callable[[argparse.ArgumentParser], None]
) -> argparse.ArgumentParser:
    """Add the ``eval`` command; ``common`` adds --config, --set, --json and -v."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "eval", help="measure detection, grounding, pose and grasp accuracy on a dataset"
    )
    parser.add_argument("dataset", help="a dataset folder or its dataset.json (e.g. eval/)")
    parser.add_argument(
        "--report", metavar="DIR", help="write summary.md/.json, per-query records and PNG plots"
    )
    parser.add_argument(
        "--export",
        metavar="DIR",
        help="also write every evaluated frame (generated scenes too) in the dataset format",
    )
    parser.add_argument(
        "--only", metavar="TEXT", default="", help="evaluate only frames whose name contains TEXT"
    )
    parser.add_argument(
        "--feed",
        metavar="WHAT",
        help="override every frame's fed ground truth: 'boxes', 'masks', 'boxes,masks' or "
        "'none' (e.g. --feed boxes --set segmenter.backend=depth measures that segmenter)",
    )
    common(parser)
    return parser


def evaluate(
    dataset_path: str,
    config: str | None = None,
    overrides: Sequence[str] = (),
    *,
    report: str | None = None,
    export: str | None = None,
    only: str = "",
    feed: frozenset[str] | None = None,
) -> dict[str, Any]:
    """Evaluate a dataset; returns the summary (see :func:`.report.summarise`).

    report: a folder for the summary, records and plots. export: a folder to write
    every evaluated frame to, in the dataset format. only: a frame-name filter.
    feed: replaces every frame's fed ground truth.
    """
    from ..config import load_config
    from ..runtime import Perception
    from .dataset import load_dataset, write_frame, write_manifest
    from .feed import eval_registry
    from .report import summarise, write_report
    from .runner import run_eval

    for option, folder in (("--report", report), ("--export", export)):
        _check_output_folder(option, folder)
    dataset = load_dataset(dataset_path)
    perception = Perception(load_config(config, overrides), eval_registry())
    exported: list[str] = []

    def frames() -> Iterator[Any]:
        for case in dataset.frames(only):
            if feed is not None:
                # a frame whose true boxes are no longer fed measures its detector
                measure = case.measure_detection or "boxes" not in feed
                case = dataclasses.replace(case, feed=feed, measure_detection=measure)
            if export:
                exported.append(write_frame(case, f"{export}/{case.name}").name)
            yield case

    run = run_eval(frames(), perception, dataset=dataset.name, progress=log.info)
    summary = summarise(run, dataset.thresholds)
    if export:
        write_manifest(export, dataset.name, exported, dataset.thresholds)
    if report:
        for path in write_report(run, summary, report):
            log.info("wrote %s", path)
    return summary


def run_command(args: argparse.Namespace) -> int:
    """Run the evaluation the parsed ``args`` describe; returns the exit status."""
    from .report import to_markdown

    summary = evaluate(
        args.dataset,
        args.config,
        args.overrides,
        report=args.report,
        export=args.export,
        only=args.only,
        feed=_parse_feed(args.feed),
    )
    if args.json:
        from ..jsonio import envelope

        print(json.dumps(envelope("eval", result=summary)))
    else:
        print(to_markdown(summary))
    return 0 if summary.get("passed", True) else 1


def _check_output_folder(option: str, folder: str | None) -> None:
    """InputError before anything runs when ``folder`` cannot become an output folder:
    an existing file or device, or a parent that is not a writable directory."""
    import os

    from ..failures import InputError

    if not folder:
        return
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise InputError(
            f"{option}: {folder[:200]} exists and is not a folder",
            hints=[Hint.fix_input(f"pass a new or existing folder to {option}")],
        )
    parent = path if path.is_dir() else next((p for p in path.parents if p.exists()), Path("."))
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{option}: cannot write under {str(parent)[:200]}")


def _parse_feed(text: str | None) -> frozenset[str] | None:
    from ..failures import InputError
    from .cases import FEEDS

    if text is None:
        return None
    parts = {p.strip() for p in text.split(",") if p.strip()} - {"none"}
    if not parts <= set(FEEDS):
        raise InputError(
            f"--feed: expected 'none' or a comma list of {', '.join(FEEDS)}, got {text!r}"
        )
    return frozenset(parts)
