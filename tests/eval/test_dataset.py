"""The dataset format: write → read round trips, folder discovery, real-image cases, errors."""

import json
from pathlib import Path

import numpy as np
import pytest

from vlaskills.eval.cases import Category
from vlaskills.eval.dataset import load_dataset, load_frame_dir
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.eval.writer import write_dataset, write_frame
from vlaskills.failures import InputError

EVAL_SET = Path(__file__).resolve().parents[2] / "eval"


@pytest.fixture(scope="module")
def generated():
    return generate_scene(SceneSpec("tabletop", 4, "medium", noise=("none", "realistic")))


@pytest.mark.parametrize("index", [0, 1])
def test_a_generated_frame_round_trips(tmp_path, generated, index):
    case = generated[index]
    folder = write_frame(case, tmp_path / case.name)
    # exact depth is not whole millimetres: .npy; the realistic preset stores mm: 16-bit PNG
    assert (folder / ("depth.npy" if index == 0 else "depth.png")).exists()
    back = load_frame_dir(folder)
    assert back.name == case.name and back.feed == case.feed and back.overrides == case.overrides
    assert back.tags == case.tags and back.queries == case.queries
    assert np.array_equal(back.frame.rgb, case.frame.rgb)
    assert np.allclose(back.frame.depth, case.frame.depth, atol=1e-6)
    assert back.frame.intrinsics == case.frame.intrinsics
    for a, b in zip(back.objects, case.objects, strict=True):
        assert (a.id, a.label, a.colour) == (b.id, b.label, b.colour)
        assert np.allclose(a.bbox, b.bbox) and np.array_equal(a.mask, b.mask)
        assert np.allclose(a.pose.position, b.pose.position, atol=1e-6)
        assert np.allclose(a.pose.visible_centroid, b.pose.visible_centroid, atol=1e-6)
        assert a.pose.shape == b.pose.shape and a.occlusion == pytest.approx(b.occlusion)
    coco = json.loads((folder / "annotations.json").read_text())
    assert {"images", "categories", "annotations"} <= set(coco)
    assert all(isinstance(a["segmentation"]["counts"], str) for a in coco["annotations"])


def test_dataset_discovery_modes(tmp_path, generated):
    assert write_dataset(generated, tmp_path / "set", "mine") == 2
    listed = load_dataset(tmp_path / "set")
    assert listed.name == "mine" and listed.frame_count == 2
    (tmp_path / "set" / "dataset.json").unlink()  # a plain folder of frame folders
    found = load_dataset(tmp_path / "set")
    assert [p.name for p in found.frame_dirs] == sorted(c.name for c in generated)
    single = load_dataset(tmp_path / "set" / generated[0].name)
    assert len(single.frame_dirs) == 1


def test_the_committed_eval_set_loads():
    dataset = load_dataset(EVAL_SET)
    assert dataset.scenes and len(dataset.frame_dirs) == 4 and dataset.thresholds
    for folder in dataset.frame_dirs:
        case = load_frame_dir(folder)
        assert case.objects and case.queries and case.tags["source"] == "real"
        for obj in case.objects:
            x1, y1, x2, y2 = obj.bbox
            assert 0 <= x1 < x2 <= case.frame.width and 0 <= y1 < y2 <= case.frame.height
        # the real frames' queries run the configured detector, never labelled boxes
        assert not case.feed and case.measure_detection
        coco = json.loads((folder / "annotations.json").read_text())
        assert all(set(c) == {"id", "name"} for c in coco["categories"])  # no detector_labels
    middlebury = load_frame_dir(EVAL_SET / "real" / "middlebury")
    assert middlebury.frame.depth is not None
    assert 1.0 < float(np.median(middlebury.frame.depth[middlebury.frame.depth > 0])) < 4.0


def test_old_detector_labels_are_read_and_ignored(tmp_path):
    """Which detector labels are a class is the text matcher's call, not the file's."""
    (tmp_path / "frame.json").write_text('{"rgb": "skimage:coffee"}')
    coco = {
        "categories": [{"id": 1, "name": "cup", "detector_labels": ["Mug", "Coffee cup"]}],
        "annotations": [{"id": 1, "category_id": 1, "bbox": [174, 19, 234, 287]}],
    }
    (tmp_path / "annotations.json").write_text(json.dumps(coco))
    case = load_frame_dir(tmp_path)
    assert case.categories == (Category("cup"),)
    assert not hasattr(case.categories[0], "detector_labels")


@pytest.mark.parametrize(
    ("files", "message"),
    [
        ({}, "no dataset.json"),
        ({"f/annotations.json": "{}"}, "no rgb.png"),
        (
            {"f/annotations.json": "not json", "f/frame.json": '{"rgb": "skimage:coffee"}'},
            "not readable",
        ),
        (
            {"f/annotations.json": "{}", "f/frame.json": '{"rgb": "skimage:nothing"}'},
            "no sample image",
        ),
        (
            {
                "f/frame.json": '{"rgb": "skimage:coffee"}',
                "f/annotations.json": json.dumps(
                    {"categories": [], "annotations": [{"id": 1, "bbox": [0, 0, 1, 1]}]}
                ),
            },
            "bad annotation",
        ),
        (
            {
                "f/frame.json": '{"rgb": "skimage:coffee"}',
                "f/annotations.json": "{}",
                "f/queries.json": '{"queries": [{"query": "mug"}]}',
            },
            "either target ids or failure codes",
        ),
    ],
)
def test_bad_datasets_say_what_is_wrong(tmp_path, files, message):
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=message):
        list(load_dataset(tmp_path).frames())
