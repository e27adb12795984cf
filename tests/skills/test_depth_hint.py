"""A miss the depth detector can answer says so: "the box on the bottom shelf" on the real
Middlebury frame, where the default colour detectors see no box (skills/_depth_hint.py).

Real models (the default config), real depth; the hint is followed as a planner would
(its ``retry_with`` settings as overrides) and must end on the bottom-shelf carton.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from vlaskills.config import load_config
from vlaskills.eval.dataset import load_frame_dir
from vlaskills.eval.metrics import truth_for_box
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.hints import HintAction, HintKind, overrides
from vlaskills.runtime import Perception
from vlaskills.skills.registry import run_skill
from vlaskills.skills.results import FindResult
from vlaskills.timing import RunContext

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def case():
    return load_frame_dir(ROOT / "eval" / "real" / "middlebury")


@pytest.fixture(scope="module")
def perception():
    return Perception(load_config(None))


def _find(perception, frame, query):
    return run_skill("find_object", perception, frame, {"query": query}, RunContext())


def _depth_hints(out):
    return [
        h
        for h in out.hints
        if h.action is HintAction.RETRY_WITH and "detector.backend" in h.args["set"]
    ]


def test_a_box_miss_offers_the_depth_detector_and_following_it_finds_the_box(case, perception):
    out = _find(perception, case.frame, "the box on the bottom shelf")
    assert isinstance(out, SkillFailure) and out.code is FailureCode.NOT_FOUND, out
    (hint,) = _depth_hints(out)
    assert out.hints[0] is hint  # first: it pursues the object asked for
    assert hint.kind is HintKind.RECOVERY
    assert hint.args["set"] == {"detector.backend": "depth_objects"}
    assert "box" in hint.text
    boxes = out.evidence["depth_candidates"]
    assert boxes and all(c["label"] == "box" for c in boxes)
    retry = perception.derive(load_config(None, overrides(hint)))
    found = _find(retry, case.frame, "the box on the bottom shelf")
    assert isinstance(found, FindResult), found
    truth = truth_for_box(found.target.bbox, case.objects)
    assert truth is not None and truth.id == 4, found.target.bbox


@pytest.mark.parametrize(
    "query",
    [
        "the box on the left",  # ranks: the depth detector misses the two small boxes there
        "the farthest box",
        "toaster",  # nothing in the depth image is shaped as a toaster is named
    ],
)
def test_no_depth_hint_where_following_it_could_end_elsewhere(case, perception, query):
    out = _find(perception, case.frame, query)
    assert isinstance(out, SkillFailure)
    assert _depth_hints(out) == [], [h.text for h in out.hints]


def test_no_depth_hint_without_depth_or_when_depth_is_already_used(case, perception):
    colour_only = dataclasses.replace(case.frame, depth=None)
    out = _find(perception, colour_only, "the box on the bottom shelf")
    assert isinstance(out, SkillFailure) and _depth_hints(out) == []
    depth = perception.derive(load_config(None, ["detector.backend=depth_objects"]))
    out = _find(depth, case.frame, "toaster")
    assert isinstance(out, SkillFailure) and _depth_hints(out) == []


def test_a_box_absent_from_a_depth_scene_is_not_found_with_either_detector(perception):
    # generated tabletop, seed 2: cups, bottles and apples, no box; the depth detector
    # reads no RGB tiles, so its miss is NOT_FOUND (zooming on tiles once raised NO_DEPTH)
    (scene,) = generate_scene(SceneSpec("tabletop", seed=2, clutter="low", noise=("none",)))
    assert "box" not in {t.label for t in scene.objects}
    depth = perception.derive(load_config(None, ["detector.backend=depth_objects"]))
    for runtime in (perception, depth):
        out = _find(runtime, scene.frame, "the box")
        assert isinstance(out, SkillFailure) and out.code is FailureCode.NOT_FOUND, out
        assert _depth_hints(out) == []


@pytest.mark.parametrize("fill", [0.0, float("nan"), float("inf")])
def test_depth_without_readings_leaves_the_miss_as_it_was(case, perception, fill):
    blank = dataclasses.replace(case.frame, depth=np.full(case.frame.depth.shape, fill, np.float32))
    out = _find(perception, blank, "the box on the bottom shelf")
    assert isinstance(out, SkillFailure) and out.code is FailureCode.NOT_FOUND, out
    assert _depth_hints(out) == []


def test_a_can_miss_offers_the_cylinders_to_confirm_never_as_an_answer(perception):
    # generated tabletop, seed 2: cups and bottles (cylinders) and apples; "can" has no
    # colour-detector label, and the depth detector's cylinders are only more general
    (scene,) = generate_scene(SceneSpec("tabletop", seed=2, clutter="low", noise=("none",)))
    out = _find(perception, scene.frame, "the can")
    assert isinstance(out, SkillFailure) and out.code is FailureCode.NOT_FOUND, out
    (hint,) = _depth_hints(out)
    assert out.hints[0] is hint and hint.kind is HintKind.RECOVERY
    assert "cylinder" in hint.text and "confirm" in hint.text
    candidates = out.evidence["depth_candidates"]
    assert candidates and all(c["needs_confirmation"] for c in candidates)
    for c in candidates:  # each a real cup or bottle of the scene
        truth = truth_for_box(c["bbox"], scene.objects)
        assert truth is not None and truth.label in ("cup", "bottle"), c
    retry = perception.derive(load_config(None, overrides(hint)))
    again = _find(retry, scene.frame, "the can")
    assert isinstance(again, SkillFailure) and again.code is FailureCode.NOT_FOUND, again
    assert again.hints[0].action is HintAction.VERIFY_CANDIDATE
    assert _depth_hints(again) == []  # the depth detector in use: no second retry


@pytest.mark.parametrize("noun", ["thing", "item"])
def test_a_thing_or_an_item_is_any_object_as_object_is(perception, noun):
    # "the thing on the table" names no kind: the same answer as "the object on the table"
    (scene,) = generate_scene(SceneSpec("tabletop", seed=2, clutter="low", noise=("none",)))
    depth = perception.derive(load_config(None, ["detector.backend=depth_objects"]))
    for runtime in (perception, depth):
        plain = _find(runtime, scene.frame, "the object")
        same = _find(runtime, scene.frame, f"the {noun}")
        assert type(same) is type(plain)
        if isinstance(plain, SkillFailure):
            assert same.code is plain.code, same.message
            assert same.evidence.get("candidates") == plain.evidence.get("candidates")
        else:
            assert same.target.bbox == plain.target.bbox
    out = _find(depth, scene.frame, f"the {noun}")
    assert not (isinstance(out, SkillFailure) and out.code is FailureCode.NOT_FOUND), out


@pytest.mark.parametrize(("query", "depth_pass"), [("the red bin", False), ("the box", True)])
def test_a_noun_no_shape_names_costs_no_depth_pass(case, perception, query, depth_pass):
    # "bin" names no shape, not even a more general one: the miss is told without the
    # depth detector; "box" is a shape, so its miss looks at the depth
    fresh = perception.derive(perception.config)
    fresh.frame_cache = type(perception.frame_cache)(8)
    out = _find(fresh, case.frame, query)
    assert isinstance(out, SkillFailure) and out.code is FailureCode.NOT_FOUND
    assert fresh.frame_cache.misses["detections"] == (2 if depth_pass else 1)
    assert bool(_depth_hints(out)) == depth_pass
