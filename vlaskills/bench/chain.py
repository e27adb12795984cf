"""The default find on the Middlebury RGB-D frame, and a planner's whole chain on one frame.

Two sections of ``vlaskills bench``, both through :class:`~vlaskills.serving.SkillServer`
(the path every face takes) with the configuration as given (the default: the learned
mask, pose from depth, masking what ``segmentation.candidates`` says):

- ``middlebury_default_find``: ``find_object`` on the native 741x500 Middlebury 2014
  motorcycle RGB-D frame (:func:`vlaskills.samples.middlebury_frame`), cycling through
  the queries of its eval set (``eval/real/middlebury/queries.json``), one run per
  query in order, ``repeat`` runs in all. Each run gets a new Frame, as a camera
  delivers one: new arrays whose corner pixel differs from the run before, so no
  per-frame cache spans two runs;
- ``chain``: find → verify → localize → grasp (four skill calls, as a planner makes
  them) on one new frame, against a single find on another new frame, alternating;
  ``ratio`` = chain median / find median (target ≤ 1.3: the later calls reuse what the
  first computed on that frame, where a per-frame cache does so).

Every figure is a median and a p95 over the runs (ms).
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import SkillFailure
from ..runtime import Perception
from ..samples import middlebury_frame
from ..types import Frame
from .measure import summarize

__all__ = [
    "CHAIN_QUERY",
    "CHAIN_RATIO_TARGET",
    "camera_frames",
    "chain_bench",
    "eval_queries",
    "format_chain",
    "middlebury_find_bench",
    "skill_ms",
]

EVAL_QUERIES = Path(__file__).resolve().parents[2] / "eval" / "real" / "middlebury" / "queries.json"
# the eval set's find_object queries, for an installed package without the eval folder
FALLBACK_QUERIES = ("the motorcycle", "motorbike", "the bottle", "the yellow bottle", "the box")
CHAIN_QUERY = "the yellow bottle"  # found on the frame, small enough for the gripper
CHAIN_DESCRIPTION = "yellow bottle"
CHAIN_RATIO_TARGET = 1.3
FRAME_NOTE = (
    "a new Frame each run (new arrays, the corner pixel varied: no per-frame cache spans runs)"
)


def eval_queries(path: Path = EVAL_QUERIES) -> tuple[str, ...]:
    """The find_object queries of the Middlebury eval frame, in file order."""
    if not path.is_file():
        return FALLBACK_QUERIES
    rows = json.loads(path.read_text()).get("queries", [])
    return tuple(r["query"] for r in rows if r.get("skill", "find_object") == "find_object")


def camera_frames(native: Frame, start: int = 0) -> Iterator[Frame]:
    """New frames of the same scene, as a camera delivers them: run ``i`` has its own
    arrays, and its top-left pixel's red value is ``i % 251`` (the content differs from
    the frames before it; nothing a detector would notice)."""
    i = start
    while True:
        rgb = native.rgb.copy()
        rgb[0, 0, 0] = i % 251
        depth = None if native.depth is None else native.depth.copy()
        yield Frame(rgb=rgb, depth=depth, intrinsics=native.intrinsics, frame_id=native.frame_id)
        i += 1


def skill_ms(timing_ms: Mapping[str, float]) -> float:
    """A run's own time from its stage timings: the top-level stages (``model``, not
    ``model.nanodet``, which ``model`` contains)."""
    return float(sum(v for k, v in timing_ms.items() if "." not in k))


def outcome_name(outcome: Any) -> str:
    return outcome.code.value if isinstance(outcome, SkillFailure) else "ok"


def middlebury_find_bench(
    perception: Perception, repeat: int = 30, queries: Sequence[str] | None = None
) -> dict[str, Any]:
    """``repeat`` default finds on new native Middlebury frames, cycling ``queries``
    (default: the eval set's), after one warm-up find (models load)."""
    from ..serving.server import SkillServer

    queries = tuple(queries or eval_queries())
    native = middlebury_frame()
    server = SkillServer(perception)
    frames = camera_frames(native)
    server.run("find_object", next(frames), {"query": queries[0]})  # warm-up: loads
    samples: list[float] = []
    stages: dict[str, list[float]] = {}
    outcomes: Counter[str] = Counter()
    per_query: dict[str, list[float]] = {}
    for i in range(repeat):
        query = queries[i % len(queries)]
        context = server.context()
        start = time.perf_counter()
        outcome = server.run("find_object", next(frames), {"query": query}, context=context)
        ms = (time.perf_counter() - start) * 1000
        samples.append(ms)
        per_query.setdefault(query, []).append(ms)
        outcomes[outcome_name(outcome)] += 1
        for name, value in context.timings.ms.items():
            if "." not in name:
                stages.setdefault(name, []).append(value)
    config = perception.config
    return {
        "frame": f"Middlebury 2014 motorcycle RGB-D, native {native.width}x{native.height}",
        "frames": FRAME_NOTE,
        "detector": config.detector.backend,
        "segmenter": config.segmenter.backend,
        "candidates_masked": getattr(config.segmentation, "candidates", "target"),
        "queries": len(set(per_query)),
        "eval_queries": len(queries),
        "find": summarize(samples),
        # a stage absent from a run (zoom, pose on a miss) is left out of its row
        "stages": {k: summarize(v) for k, v in stages.items()},
        "outcomes": dict(outcomes),
        "slowest_queries_ms": dict(
            sorted(
                ((q, round(float(np.median(v)), 1)) for q, v in per_query.items()),
                key=lambda kv: -kv[1],
            )[:5]
        ),
    }


def chain_bench(
    perception: Perception,
    repeat: int = 30,
    query: str = CHAIN_QUERY,
    description: str = CHAIN_DESCRIPTION,
) -> dict[str, Any]:
    """find → verify → localize → grasp on one new frame vs one find on another."""
    from ..serving.server import SkillServer

    server = SkillServer(perception)
    frames = camera_frames(middlebury_frame(), start=1000)
    steps = ("find_object", "verify_object", "localize_pose", "propose_grasp")

    def chain(frame: Frame) -> tuple[dict[str, float], dict[str, str]]:
        times: dict[str, float] = {}
        outcomes: dict[str, str] = {}
        box: tuple[float, ...] = ()
        for skill in steps:
            args: dict[str, Any] = {"query": query}
            if skill == "verify_object":
                args = {"description": description, **({"box": box} if box else {})}
            start = time.perf_counter()
            outcome = server.run(skill, frame, args)
            times[skill] = (time.perf_counter() - start) * 1000
            outcomes[skill] = outcome_name(outcome)
            target = getattr(outcome, "target", None)  # a find's FindResult
            if skill == "find_object" and target is not None:
                box = tuple(float(v) for v in target.bbox)
        return times, outcomes

    def single(frame: Frame) -> float:
        start = time.perf_counter()
        server.run("find_object", frame, {"query": query})
        return (time.perf_counter() - start) * 1000

    chain(next(frames))  # warm-up: every role's models load
    single(next(frames))
    totals, finds = [], []
    per_step: dict[str, list[float]] = {s: [] for s in steps}
    outcomes: dict[str, str] = {}
    for _ in range(repeat):  # alternating, so machine load drifts over both alike
        times, outcomes = chain(next(frames))
        totals.append(sum(times.values()))
        for skill, ms in times.items():
            per_step[skill].append(ms)
        finds.append(single(next(frames)))
    chain_row, find_row = summarize(totals), summarize(finds)
    ratio = chain_row["median_ms"] / find_row["median_ms"] if find_row["median_ms"] else None
    return {
        "frame": "Middlebury 2014 motorcycle RGB-D, native 741x500; " + FRAME_NOTE,
        "query": query,
        "description": description,
        "chain": chain_row,
        "single_find": find_row,
        "steps": {k: summarize(v) for k, v in per_step.items()},
        "outcomes": outcomes,
        "ratio": None if ratio is None else round(ratio, 3),
        "ratio_target": CHAIN_RATIO_TARGET,
    }


def _cell(row: Mapping[str, Any] | None) -> str:
    if not row:
        return f"{'-':>10}{'-':>10}"
    return f"{row['median_ms']:>10.2f}{row['p95_ms']:>10.2f}"


def format_chain(report: Mapping[str, Any]) -> list[str]:
    """Text lines for the ``middlebury_default_find`` and ``chain`` sections present."""
    width = 44
    lines: list[str] = []
    m = report.get("middlebury_default_find")
    if m:
        lines.append(
            f"default find on {m['frame']} ({m['detector']} + {m['segmenter']} masks "
            f"[{m['candidates_masked']}], pose), {m['queries']} of {m['eval_queries']} eval "
            f"queries, {m['frames']}:"
        )
        lines.append(f"{'':<{width}}{'median ms':>10}{'p95 ms':>10}")
        lines.append(f"{'  find':<{width}}{_cell(m['find'])}  → {m['outcomes']}")
        for name, row in m["stages"].items():
            lines.append(f"{'    ' + name:<{width}}{_cell(row)}")
    c = report.get("chain")
    if c:
        lines.append(
            f"find → verify → localize → grasp on one frame, '{c['query']}' "
            f"(verify '{c['description']}'):"
        )
        lines.append(f"{'  chain (4 calls)':<{width}}{_cell(c['chain'])}  → {c['outcomes']}")
        for name, row in c["steps"].items():
            lines.append(f"{'    ' + name:<{width}}{_cell(row)}")
        lines.append(f"{'  single find':<{width}}{_cell(c['single_find'])}")
        ratio = "-" if c["ratio"] is None else f"{c['ratio']:.3f}"
        lines.append(f"  chain / find: {ratio} (target ≤ {c['ratio_target']:.1f})")
    return lines
