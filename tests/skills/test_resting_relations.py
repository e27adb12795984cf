"""Relations against the surfaces objects rest on: "on the bottom shelf", "on the top shelf".

Real depth (Middlebury 2014: the four cardboard boxes on a shelf, annotation 4 on
the bottom board) and a generated shelf scene (vlaskills.eval.scenes, realistic
depth) with a cup on each of two boards; the ``depth_objects`` detector names the
solids by shape, so "the box" and "the cylinder" need no RGB label.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from vlaskills.config import load_config
from vlaskills.eval.dataset import load_frame_dir
from vlaskills.eval.metrics import truth_for_box
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.failures import SkillFailure
from vlaskills.perception.query_parser import support_reference
from vlaskills.runtime import Perception
from vlaskills.skills.registry import run_skill
from vlaskills.skills.results import FindResult
from vlaskills.timing import RunContext

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("reference", "expected"),
    [
        ("bottom shelf", ("shelf", "bottom")),
        ("top shelf", ("shelf", "top")),
        ("upper shelf", ("shelf", "top")),
        ("shelf", ("shelf", None)),
        ("table", ("table", None)),
        ("wooden table", None),  # not only a level: the detector's table, as before
        ("laptop", None),
    ],
)
def test_support_references(reference, expected):
    assert support_reference(reference) == expected


def _find(perception: Perception, frame, query: str) -> FindResult:
    out = run_skill("find_object", perception, frame, {"query": query}, RunContext())
    assert not isinstance(out, SkillFailure), out.message
    assert isinstance(out, FindResult)
    return out


def test_middlebury_box_on_the_bottom_shelf():
    case = load_frame_dir(ROOT / "eval" / "real" / "middlebury")
    perception = Perception(load_config(None, ["detector.backend=depth_objects"]))
    found = _find(perception, case.frame, "the box on the bottom shelf")
    truth = truth_for_box(found.target.bbox, case.objects)
    assert truth is not None and truth.id == 4, found.target.bbox
    (step,) = [s for s in found.grounding.steps if s.startswith("on the bottom shelf")]
    assert "m along up" in step  # the surface (or base level) and its height are reported
    # three cartons stand on the top board: one of them, or "say which" naming only them
    out = run_skill(
        "find_object", perception, case.frame, {"query": "the box on the top shelf"}, RunContext()
    )
    if isinstance(out, SkillFailure):
        assert out.code == "AMBIGUOUS", out.message
        boxes = [c["bbox"] for c in out.evidence["candidates"]]
    else:
        boxes = [out.target.bbox]
    ids = {getattr(truth_for_box(b, case.objects), "id", None) for b in boxes}
    assert ids and ids <= {1, 2, 3}, (ids, boxes)


def test_generated_shelf_cylinder_on_the_top_and_bottom_shelf():
    # seed 2, low clutter: a cup on each board (object 1 on the top one, 3 below)
    (case,) = generate_scene(SceneSpec("shelf", seed=2, clutter="low", noise=("realistic",)))
    perception = Perception(
        load_config(None, ["detector.backend=depth_objects", "segmenter.backend=box"])
    )
    for query, target in (
        ("the cylinder on the top shelf", 1),
        ("the cylinder on the bottom shelf", 3),
    ):
        found = _find(perception, case.frame, query)
        truth = truth_for_box(found.target.bbox, case.objects)
        assert truth is not None and truth.id == target, (query, found.grounding.steps)
