"""The MCP verify_object tool passes only what it checked (the same registry function)."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlaskills.mcp.service import SkillService, ToolCallError

pytestmark = pytest.mark.model

COFFEE_CUP = [178, 18, 418, 305]


@pytest.fixture(scope="module")
def service(perception, samples: Path) -> SkillService:
    return SkillService(perception, image_root=samples)


def _call(service: SkillService, samples: Path, **arguments) -> dict:
    arguments["image"] = str(samples / "coffee.png")
    return service.call("verify_object", service.check("verify_object", arguments))


@pytest.mark.parametrize(
    ("description", "box", "code"),
    [
        ("blue xylophone", [0, 0, 10, 10], "VERIFICATION_FAILED"),  # passed, margin 0, before
        ("xylophone", [0, 0, 10, 10], "BACKEND_UNAVAILABLE"),  # no label means it
        ("giraffe", [0, 0, 10, 10], "VERIFICATION_FAILED"),  # a COCO label, not re-detected
        ("cup", [0, 0, 10, 10], "VERIFICATION_FAILED"),
        ("blue cup", COFFEE_CUP, "VERIFICATION_FAILED"),
        ("ceramic cup", COFFEE_CUP, "BACKEND_UNAVAILABLE"),
    ],
)
def test_a_box_is_verified_for_every_word(service, samples, description, box, code):
    payload = _call(service, samples, description=description, box=box)
    assert payload["ok"] is False and payload["failure"]["code"] == code
    assert payload["failure"]["evidence"]["target"]["bbox"] == [float(v) for v in box]


def test_a_box_that_holds_what_it_says_passes_with_evidence(service, samples):
    payload = _call(service, samples, description="red cup", box=COFFEE_CUP)
    assert payload["ok"] is True
    verification = payload["result"]["verification"]
    assert verification["passed"] is True
    assert verification["verifier"] == "color + fusion re-detection"
    scores = verification["scores"]
    assert scores["cup (re-detected)"] > 0.5
    assert scores["cup (re-detected)"] == max(
        p for label, p in scores.items() if label.endswith("(re-detected)")
    )
    assert scores["red cup"] > scores["blue cup"]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"description": "red cup", "box": [1000, 1000, 1200, 1300]}, "outside the 600x400"),
        ({"description": "red cup", "box": [-30, -30, -1, -1]}, "outside the 600x400"),
        ({"description": "the"}, "names no object"),
        ({"description": "cup\x00", "box": COFFEE_CUP}, "control character"),
    ],
)
def test_bad_boxes_and_descriptions_are_argument_errors(service, samples, arguments, message):
    with pytest.raises(ToolCallError, match=message):
        _call(service, samples, **arguments)
