"""The committed eval set (eval/) meets its thresholds: a regression fails the build.

Runs the evaluation `vlaskills eval eval/ --report DIR` runs, in-process, and checks
every threshold in eval/dataset.json, the targets of issue 7, and that the report's
plots are real images. About 80-120 s on 2 cores.
"""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from vlaskills.eval.cli import evaluate

pytestmark = [pytest.mark.model, pytest.mark.slow]

EVAL_SET = Path(__file__).resolve().parents[2] / "eval"


@pytest.fixture(scope="module")
def report(tmp_path_factory, model_store):
    return tmp_path_factory.mktemp("report")


@pytest.fixture(scope="module")
def summary(report):
    result = evaluate(str(EVAL_SET), report=str(report))
    return (0 if result["passed"] else 1), result


def test_every_threshold_holds(summary):
    status, result = summary
    failed = [c for c in result["checks"] if not c["passed"]]
    assert not failed, json.dumps(failed, indent=1)
    assert result["passed"] is True and status == 0
    assert len(result["checks"]) >= 10


def test_issue_targets(summary):
    _, result = summary
    pose = result["pose"]["by_noise"]
    assert pose["none"]["surface_error_mm"]["median"] <= 5
    assert pose["realistic"]["surface_error_mm"]["median"] <= 15
    assert pose["none"]["shape_centre_error_mm"]["median"] <= 5
    assert pose["realistic"]["shape_centre_error_mm"]["median"] <= 15
    assert pose["realistic"]["principal_axis_error_deg"]["median"] <= 5
    assert result["grounding"]["accuracy"] >= 0.9 and result["grounding"]["count"] >= 300


def test_every_part_was_measured(summary):
    _, result = summary
    kinds = result["queries"]["by_kind"]
    assert {"colour", "relation", "superlative", "absent", "grasp"} <= set(kinds)
    assert result["detection"]["frames"] == 4  # the real-image cases
    detection = result["detection"]
    assert detection["objects"] == 26 and 0 < detection["known_objects"] <= 26
    # recall per class, over every labelled class of the real frames
    assert set(detection["by_class"]) >= {"cup", "person", "cat", "motorcycle", "box", "bottle"}
    assert all(c["recall"] is not None for c in detection["by_class"].values())
    # query accuracy per real frame; middlebury's queries run the detector too
    by_frame = result["queries"]["by_frame"]
    assert set(by_frame) == {"real-coffee", "real-astronaut", "real-chelsea", "real-middlebury"}
    assert by_frame["real-middlebury"]["count"] == 26
    assert result["grasp"]["checked"] > 0
    assert result["latency_ms"]["find_object"]["n"] > 100


def test_report_files_and_plots_are_real(report, summary):
    names = {p.name for p in report.iterdir()}
    assert {"summary.json", "summary.md", "queries.jsonl", "poses.jsonl"} <= names
    plots = sorted(report.glob("*.png"))
    assert {p.name for p in plots} == {
        "pose_error_vs_distance.png",
        "pose_error_vs_noise.png",
        "pose_error_vs_occlusion.png",
        "query_outcomes.png",
    }
    for path in plots:
        image = cv2.imread(str(path))
        assert image is not None and image.shape[0] > 300 and image.shape[1] > 800
        # a plot, not a blank canvas: many distinct colours and ink on the page
        assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50
        assert (image < 200).any(axis=2).mean() > 0.01
