"""The depth_objects detector on real RGB-D (Middlebury 2014) and on generated scenes.

Middlebury: the four cardboard boxes on the right-hand shelf (annotations 1-4 of
eval/real/middlebury, the smallest 42 x 26 px) must come back as "box"; no "box"
answer may be a bin (annotations 8, 9, 12) or the bench (7); the same holds for that
depth stored in millimetres and with a little noise added. Generated scenes
(vlaskills.eval.scenes: tables and shelves with boxes, cups, bottles, apples under
exact and sensor-like depth): recall of the objects at most 30 % occluded and the
shape label of each found one. The measured numbers are printed (-s shows them).
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from vlaskills.backends import Detector, detect_frame
from vlaskills.config import RoleConfig
from vlaskills.eval.dataset import load_frame_dir
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.failures import ConfigError, FailureCode, InputError
from vlaskills.models import ModelStore
from vlaskills.perception_plugins.depth_objects import DepthObjectDetector, DepthObjectsParams
from vlaskills.plugins import Registry
from vlaskills.types import Detections, Frame

ROOT = Path(__file__).resolve().parents[2]
CARDBOARD = (1, 2, 3, 4)  # annotation ids of the four cardboard boxes
NOT_BOXES = {7: "bench", 8: "bin", 9: "bin", 12: "bin"}
SHAPE_OF = {"cup": "cylinder", "bottle": "cylinder", "box": "box", "apple": "sphere"}


def _iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _as_delivered(depth: np.ndarray, variant: str) -> np.ndarray:
    """The same depth as a sensor or a file delivers it: "millimetre" as a 16-bit PNG
    stores it (the demo's motorcycle_depth.png), "noise-<seed>" with 0.3 mm of white
    noise added (a third of the depth's own sigma at 3.6 m): the answers must not hang
    on sub-millimetre detail."""
    if variant == "millimetre":
        return np.round(depth * 1000.0) / 1000.0
    if variant.startswith("noise-"):
        rng = np.random.default_rng(int(variant.split("-")[1]))
        return np.where(depth > 0, depth + rng.normal(0.0, 0.0003, depth.shape), 0.0)
    return depth


@pytest.fixture(scope="module", params=["float", "millimetre", "noise-0", "noise-1"])
def middlebury_case(request):
    case = load_frame_dir(ROOT / "eval" / "real" / "middlebury")
    depth = _as_delivered(case.frame.depth, request.param).astype(np.float32)
    case = dataclasses.replace(case, frame=dataclasses.replace(case.frame, depth=depth))
    detections = DepthObjectDetector().detect(case.frame.rgb, frame=case.frame)
    return case, detections


def test_middlebury_cardboard_boxes_are_boxes(middlebury_case):
    case, found = middlebury_case
    boxes = [i for i, label in enumerate(found.labels) if label == "box"]
    ious = {}
    for truth in case.objects:
        if truth.id in CARDBOARD:
            ious[truth.id] = max((_iou(found.xyxy[i], truth.bbox) for i in boxes), default=0.0)
    print("cardboard box IoUs (as 'box'):", {k: round(v, 2) for k, v in ious.items()})
    assert sum(v >= 0.5 for v in ious.values()) >= 3, ious


def test_middlebury_no_box_answer_is_a_bin_or_the_bench(middlebury_case):
    case, found = middlebury_case
    others = [t for t in case.objects if t.id in NOT_BOXES]
    wrong = [
        (NOT_BOXES[t.id], t.id, [int(v) for v in found.xyxy[i]])
        for i, label in enumerate(found.labels)
        if label == "box"
        for t in others
        if _iou(found.xyxy[i], t.bbox) >= 0.5
    ]
    print("box answers:", found.labels.count("box"), "on a bin or the bench:", wrong)
    assert wrong == []


def test_middlebury_box_answers_are_mostly_the_boxes(middlebury_case):
    """Shelf lips, patches of the back panel and flat spots of the motorcycle are pieces
    of larger surfaces (perception/pieces.py), not boxes: most "box" answers are boxes."""
    case, found = middlebury_case
    boxes = [found.xyxy[i] for i, label in enumerate(found.labels) if label == "box"]
    labelled = [t.bbox for t in case.objects if t.label == "box"]
    true = [b for b in boxes if max(_iou(b, t) for t in labelled) >= 0.5]
    print("box answers:", len(boxes), "of them labelled boxes:", len(true))
    assert len(true) >= 3 and len(true) >= 0.6 * len(boxes), (len(true), len(boxes))


def test_detections_carry_masks_shapes_and_scores(middlebury_case):
    case, found = middlebury_case
    frame = case.frame
    assert len(found) > 0
    assert set(found.labels) <= set(DepthObjectDetector.vocabulary)
    assert found.masks is not None and found.masks.shape == (len(found), *frame.depth.shape)
    assert np.all((found.scores >= 0) & (found.scores <= 1))
    for i in range(len(found)):
        mask = found.masks[i]
        v, u = np.nonzero(mask)
        assert len(v) > 0
        x1, y1, x2, y2 = found.xyxy[i]
        assert (u.min(), v.min(), u.max() + 1, v.max() + 1) == (x1, y1, x2, y2)
        assert np.all(frame.depth[mask] > 0)  # masks hold measured pixels only
    assert found.data["shape"] == found.labels
    assert all(len(c) == 3 and 0.1 < c[2] < 10 for c in found.data["centre_m"])
    assert set(found.data["source"]) == {"depth_objects"}


def test_without_depth_the_detector_says_no_depth(middlebury_case):
    case, _ = middlebury_case
    detector = DepthObjectDetector()
    with pytest.raises(InputError) as err:
        detector.detect(case.frame.rgb)
    assert err.value.code is FailureCode.NO_DEPTH
    with pytest.raises(InputError):
        detector.detect(case.frame.rgb, frame=Frame(case.frame.rgb))


class _ColourOnly:
    """A detector of the original protocol: detect(rgb) without a frame keyword."""

    vocabulary = ("thing",)

    def __init__(self) -> None:
        self.seen: list[tuple[int, ...]] = []

    def load(self) -> None:
        pass

    def detect(self, rgb, *, prompts=None, timings=None):
        self.seen.append(rgb.shape)
        return Detections.empty()


def test_detect_frame_passes_the_frame_only_to_detectors_that_take_it(middlebury_case):
    case, found = middlebury_case
    plain = _ColourOnly()
    assert isinstance(plain, Detector) and isinstance(DepthObjectDetector(), Detector)
    assert len(detect_frame(plain, case.frame)) == 0 and plain.seen == [case.frame.rgb.shape]
    again = detect_frame(DepthObjectDetector(), case.frame)
    assert again.labels == found.labels  # deterministic
    np.testing.assert_array_equal(again.xyxy, found.xyxy)


def test_registered_as_a_builtin_with_checked_params():
    registry = Registry.discover(entry_points=False)
    config = RoleConfig("depth_objects", {"depth_objects": {"min_share": 0.9, "stride_px": 1}})
    detector = registry.create("detector", config, ModelStore())
    assert isinstance(detector, DepthObjectDetector)
    assert detector.params.min_share == 0.9 and detector.params.stride_px == 1
    for bad in ({"min_share": 1.5}, {"stride_px": 0}, {"up": [0, 0, 0]}, {"max_incidence_deg": 95}):
        with pytest.raises(ConfigError):
            registry.create(
                "detector", RoleConfig("depth_objects", {"depth_objects": bad}), ModelStore()
            )


@pytest.mark.parametrize(
    ("field", "value"),
    [("stride_px", 9), ("min_share", -0.1), ("min_width_m", 2.0), ("surface_band_m", 0.0)],
)
def test_params_out_of_range_are_refused(field, value):
    with pytest.raises(ValueError, match=field.split("_")[0]):
        DepthObjectsParams(**{field: value})


def _score_scenes(layouts, seeds, noises):
    """{noise: counts} of recall (objects <= 30 % occluded), shape labels and precision."""
    detector = DepthObjectDetector()
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for layout in layouts:
        for clutter in ("low", "medium", "high"):
            for seed in seeds:
                spec = SceneSpec(layout=layout, seed=seed, clutter=clutter, noise=noises, queries=0)
                for case in generate_scene(spec):
                    c = counts[case.tags["noise"]]
                    found = detector.detect(case.frame.rgb, frame=case.frame)
                    for truth in case.objects:
                        ious = [_iou(b, truth.bbox) for b in found.xyxy]
                        best = int(np.argmax(ious)) if ious else -1
                        if truth.occlusion is None or truth.occlusion <= 0.3:
                            c["objects"] += 1
                            if best >= 0 and ious[best] >= 0.5:
                                c["found"] += 1
                                c["shape_ok"] += found.labels[best] == SHAPE_OF[truth.label]
                    for box in found.xyxy:
                        c["answers"] += 1
                        c["true"] += (
                            max((_iou(box, t.bbox) for t in case.objects), default=0) >= 0.5
                        )
    return counts


@pytest.mark.slow
def test_generated_scenes_recall_and_shapes():
    counts = _score_scenes(("tabletop", "shelf"), (0, 1), ("none", "realistic"))
    rates = {}
    for noise, c in counts.items():
        rates[noise] = {
            "recall": c["found"] / c["objects"],
            "shape": c["shape_ok"] / max(c["found"], 1),
            "precision": c["true"] / max(c["answers"], 1),
        }
        print(noise, {k: round(v, 3) for k, v in rates[noise].items()}, dict(c))
    assert rates["none"]["recall"] >= 0.9 and rates["none"]["shape"] >= 0.9
    # sensor-like depth (2.5 mm at 1 m, holes, flying pixels): measured, with a margin
    assert rates["realistic"]["recall"] >= 0.9 and rates["realistic"]["shape"] >= 0.9
    # answers that are no labelled object (IoU < 0.5): pieces of walls, boards, panels
    assert rates["none"]["precision"] >= 0.85 and rates["realistic"]["precision"] >= 0.85


def test_a_dark_box_that_dropouts_cut_apart_is_one_solid():
    """Generated shelf, seed 10 (medium clutter, realistic depth), worked on at stride 2: a
    black box keeps half its readings and the edge rules cut it into strips (IoU 0.27
    without perception/rejoin.py); rejoined, one detection covers it (0.57)."""
    spec = SceneSpec(layout="shelf", seed=10, clutter="medium", noise=("realistic",), queries=0)
    (case,) = generate_scene(spec)
    found = DepthObjectDetector(DepthObjectsParams(stride_px=2)).detect(
        case.frame.rgb, frame=case.frame
    )
    boxes = [t for t in case.objects if t.label == "box"]
    truth = max(boxes, key=lambda t: (t.bbox[2] - t.bbox[0]) * (t.bbox[3] - t.bbox[1]))
    best = max((_iou(b, truth.bbox) for b in found.xyxy), default=0.0)
    assert best >= 0.5, (truth.id, truth.bbox, best)
