"""The second look asks for the wanted labels: a fused detector runs only the members
that can name them (the tiles for "a box" run the one member that knows boxes)."""

from __future__ import annotations

import pytest

from vlaskills.perception.zoom import detect_tiles, plan_tiles
from vlaskills.runtime import Perception
from vlaskills.timing import RunContext
from vlaskills.types import Frame

pytestmark = pytest.mark.model


def _members_run(perception: Perception, frame: Frame, prompts: tuple[str, ...] | None):
    tiles = plan_tiles(frame.width, frame.height, 2, 0.2)
    context = RunContext()
    found = detect_tiles(perception.detector, frame.rgb, tiles, 10_000.0, context, prompts)
    ran = {stage.split(".", 1)[1] for stage in context.timings.ms if stage.startswith("model.")}
    return ran, found


def test_tiles_for_a_label_one_member_knows_run_that_member_alone(
    perception: Perception, middlebury: Frame
):
    vocabularies = perception.detector._vocabularies
    assert "box" in vocabularies["mobilenet_ssd"] and "box" not in vocabularies["nanodet"]
    ran, found = _members_run(perception, middlebury, ("box",))
    assert ran == {"mobilenet_ssd"}
    assert set(found.labels) <= {"box"}


def test_tiles_for_a_label_both_know_or_no_labels_run_every_member(
    perception: Perception, middlebury: Frame
):
    ran, found = _members_run(perception, middlebury, ("bottle",))
    assert ran == {"nanodet", "mobilenet_ssd"}
    assert len(found) and set(found.labels) == {"bottle"}  # the shelf bottles, closer
    ran, _ = _members_run(perception, middlebury, None)
    assert ran == {"nanodet", "mobilenet_ssd"}
