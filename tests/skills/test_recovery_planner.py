"""A naive planner that follows only recovery hints never ends on another object.

Over every labelled query of the committed real frames (eval/real: coffee,
astronaut, chelsea, the Middlebury motorcycle), plus each labelled object's
label as a query, a planner asks find_object and, on a failure, follows the
first *recovery* hint it can act on offline (change_query, retry_with,
verify_candidate; move_camera, enable_backend and fix_setup need a robot or a
person), a few steps at most. It must end on an object the query names (IoU
at least 0.5 with one of the query's labelled targets) or in a failure; where
the truth says the object is absent it must end in a failure.

The relax-threshold recovery is for a threshold stricter than the evidence:
the same frames run once with the default configuration and once with a
strict one (``detection.score_threshold=0.7``, a robot tuned for precision),
where a real object scoring below the threshold is a miss that a recovery
may resolve. Run with ``-s`` for the per-query table.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from vlaskills.config import override_config
from vlaskills.eval.cases import EvalFrame
from vlaskills.eval.dataset import load_frame_dir
from vlaskills.failures import SkillFailure
from vlaskills.hints import Hint, HintAction, HintKind, overrides
from vlaskills.perception.boxes import box_iou
from vlaskills.runtime import Perception
from vlaskills.skills.registry import run_skill

pytestmark = pytest.mark.model

REAL = Path(__file__).resolve().parents[2] / "eval" / "real"
FRAMES = ("coffee", "astronaut", "chelsea", "middlebury")
FOLLOWABLE = frozenset(
    {HintAction.CHANGE_QUERY, HintAction.RETRY_WITH, HintAction.VERIFY_CANDIDATE}
)
MAX_STEPS = 4
MATCH_IOU = 0.5
CONFIGS = {"default": (), "strict": ("detection.score_threshold=0.7",)}


@dataclass(frozen=True)
class Case:
    frame: str
    query: str
    targets: tuple[int, ...]  # empty: the truth is a failure (absent, ambiguous, ...)


@dataclass
class Run:
    case: Case
    first: str  # the first answer: a failure code or the label found
    end: str = ""
    box: tuple[float, ...] | None = None
    followed: list[Hint] = field(default_factory=list)
    substitutes: list[Hint] = field(default_factory=list)


def _cases(frame: EvalFrame, name: str) -> list[Case]:
    cases = [Case(name, q.query, q.targets) for q in frame.queries]
    for label in dict.fromkeys(o.label for o in frame.objects):
        cases.append(Case(name, label, tuple(o.id for o in frame.objects if o.label == label)))
    return cases


@pytest.fixture(scope="module")
def frames() -> dict[str, EvalFrame]:
    return {name: load_frame_dir(REAL / name) for name in FRAMES}


def _key(hint: Hint) -> str:
    return json.dumps(hint.to_json()["args"], sort_keys=True) + hint.action.value


def plan(perception: Perception, frame: EvalFrame, case: Case) -> Run:
    """Ask, then follow the first untried recovery hint the planner can act on."""
    query, settings, tried = case.query, list[str](), set[str]()
    outcome = run_skill("find_object", perception, frame.frame, {"query": query})
    run = Run(
        case, outcome.code.value if isinstance(outcome, SkillFailure) else outcome.target.label
    )
    if isinstance(outcome, SkillFailure):
        run.substitutes = [h for h in outcome.hints if h.kind is HintKind.SUBSTITUTE]
    current = perception
    for _ in range(MAX_STEPS):
        if not isinstance(outcome, SkillFailure):
            run.end, run.box = outcome.target.label, tuple(outcome.target.bbox)
            return run
        hint = next(
            (
                h
                for h in outcome.hints
                if h.kind is HintKind.RECOVERY and h.action in FOLLOWABLE and _key(h) not in tried
            ),
            None,
        )
        if hint is None:
            break
        tried.add(_key(hint))
        run.followed.append(hint)
        if hint.action is HintAction.CHANGE_QUERY:
            query = hint.args["query"]
        elif hint.action is HintAction.RETRY_WITH:
            settings += overrides(hint)
            current = perception.derive(override_config(perception.config, settings))
        if hint.action is HintAction.VERIFY_CANDIDATE:
            args = {"description": hint.args["description"], "box": hint.args["box"]}
            outcome = run_skill("verify_object", current, frame.frame, args)
        else:
            outcome = run_skill("find_object", current, frame.frame, {"query": query})
    if isinstance(outcome, SkillFailure):
        run.end = outcome.code.value
    else:
        run.end, run.box = outcome.target.label, tuple(outcome.target.bbox)
    return run


def _right(frame: EvalFrame, run: Run) -> bool:
    """The planner ended on one of the query's labelled targets (IoU >= 0.5)."""
    if run.box is None or not run.case.targets:
        return False
    boxes = np.array([frame.object(i).bbox for i in run.case.targets], np.float32)
    return bool(box_iou(np.array([run.box], np.float32), boxes).max() >= MATCH_IOU)


@pytest.fixture(scope="module")
def runs(perception, frames) -> dict[str, list[Run]]:
    out = {}
    for config, settings in CONFIGS.items():
        p = (
            perception.derive(override_config(perception.config, settings))
            if settings
            else perception
        )
        out[config] = [plan(p, frames[n], c) for n in FRAMES for c in _cases(frames[n], n)]
    return out


def _table(config: str, runs: list[Run], frames: dict[str, EvalFrame]) -> list[str]:
    lines = [f"--- {config}: {CONFIGS[config] or 'default config'}"]
    lines.append(f"{'frame':10} {'query':32} {'truth':10} {'first':16} {'end':16} follow  verdict")
    for r in runs:
        truth = ",".join(map(str, r.case.targets)) or "failure"
        if r.box is None:
            verdict = "miss" if r.case.targets else "ok (absent)"
        elif _right(frames[r.case.frame], r):
            verdict = "RESOLVED" if r.followed else "ok"
        else:
            verdict = "WRONG OBJECT" if r.followed else "first call wrong"
        steps = "+".join(h.action.value for h in r.followed) or "-"
        lines.append(
            f"{r.case.frame:10} {r.case.query[:32]:32} {truth[:10]:10} {r.first[:16]:16} "
            f"{r.end[:16]:16} {steps:7} {verdict}"
            + (
                f"  (substitutes: {', '.join(h.args['query'] for h in r.substitutes)})"
                if r.substitutes
                else ""
            )
        )
    return lines


def test_following_only_recovery_hints_never_ends_on_another_object(runs, frames):
    summary = []
    resolved_total = 0
    wrong: list[str] = []
    for config, config_runs in runs.items():
        print("\n" + "\n".join(_table(config, config_runs, frames)))
        misses = [r for r in config_runs if r.first.isupper() and r.case.targets]
        resolved = [r for r in misses if _right(frames[r.case.frame], r)]
        config_wrong = [
            f"{config} {r.case.frame} {r.case.query!r} → {r.end} {r.box}"
            for r in config_runs
            if r.followed and r.box is not None and not _right(frames[r.case.frame], r)
        ]
        wrong += config_wrong
        resolved_total += len(resolved)
        summary.append(
            f"{config}: {len(config_runs)} queries, {len(misses)} misses, "
            f"{len(resolved)} resolved by recovery hints, "
            f"{sum(1 for r in config_runs if r.substitutes)} failures offer substitutes, "
            f"{len(config_wrong)} wrong-object endings"
        )
    print("\n" + "\n".join(summary))
    assert not wrong, wrong
    # a version that offers no recovery a planner can follow fails here
    assert resolved_total > 0, summary


def test_substitutes_name_a_different_object_in_view_and_are_not_recovery(runs, frames, perception):
    """Where another object is in view, the failure offers it as a substitute: a planner
    could find it (it is there), and it is not what was asked for."""
    offered = [r for r in runs["default"] if r.substitutes]
    assert offered, "no failure offered a substitute"
    by_query = {(r.case.frame, r.case.query): r for r in offered}
    dog = by_query[("chelsea", "the dog")]
    assert [h.args["query"] for h in dog.substitutes][:1] == ["cat"]
    for r in offered:
        assert all(h.action is HintAction.CHANGE_QUERY for h in r.substitutes)
        assert not any(h in r.followed for h in r.substitutes)  # the planner never took one
    # following "cat" for "the dog" would end on the cat: another object than asked for
    frame = frames["chelsea"]
    found = run_skill("find_object", perception, frame.frame, {"query": "cat"})
    assert not isinstance(found, SkillFailure) and found.target.label == "cat"
    cat = frame.objects[0]
    assert (
        box_iou(np.array([found.target.bbox], np.float32), np.array([cat.bbox], np.float32))[0, 0]
        >= 0.5
    )
