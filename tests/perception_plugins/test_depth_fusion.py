"""The fusion detector with a shape member (depth_objects) on Middlebury 2014.

A named detection on the same object as a depth segment becomes one candidate
with the name, and the segment's mask and fit; segments no confident name covers
stay shape candidates scored share x shape_score; a colour-only frame skips the
depth member.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vlaskills.eval.dataset import load_frame_dir
from vlaskills.perception_plugins.depth_objects import DepthObjectDetector
from vlaskills.perception_plugins.fusion import FusionParams, fuse
from vlaskills.types import Detections, Frame

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def middlebury():
    case = load_frame_dir(ROOT / "eval" / "real" / "middlebury")
    return case, DepthObjectDetector().detect(case.frame.rgb, frame=case.frame)


def _box(case, object_id):
    return next(o.bbox for o in case.objects if o.id == object_id)


def test_a_named_detection_takes_the_depth_segment_it_covers(middlebury):
    case, shapes = middlebury
    bottom = np.array([_box(case, 4)], np.float32)  # the bottom-shelf cardboard box
    named = Detections(bottom, np.array([0.6], np.float32), ("Book",))
    params = FusionParams(members=("ssd", "depth_objects"))
    fused = fuse([("ssd", named), ("depth_objects", shapes)], params)
    assert len(fused) == len(shapes)  # the book took one segment, the others stayed
    assert fused.labels[0] == "book" and fused.data["source"][0] == "ssd,depth_objects"
    assert fused.data["shape"][0] == "box" and fused.data["depth_mask"][0] is not None
    assert fused.data["depth_mask"][0].shape == case.frame.depth.shape
    # the cardboard box is no longer a "box" answer: the name wins
    boxes = [fused.xyxy[i] for i, label in enumerate(fused.labels) if label == "box"]
    assert all(abs(b - bottom[0]).max() > 5 for b in boxes)
    # unnamed segments score their share times shape_score, below confident names
    alone = [i for i, s in enumerate(fused.data["source"]) if s == "depth_objects"]
    assert np.all(fused.scores[alone] <= params.shape_score + 1e-6)


def test_a_weak_name_leaves_the_segment_its_shape(middlebury):
    case, shapes = middlebury
    named = Detections(
        np.array([_box(case, 4)], np.float32), np.array([0.2], np.float32), ("Book",)
    )
    fused = fuse([("ssd", named), ("depth_objects", shapes)], FusionParams(members=("ssd",)))
    assert len(fused) == len(shapes) + 1 and fused.labels[0] == "book"
    assert fused.data["depth_mask"][0] is None


def test_fusion_member_without_depth_is_skipped():
    from vlaskills.config import RoleConfig
    from vlaskills.models import ModelStore
    from vlaskills.plugins import Registry

    registry = Registry.discover(entry_points=False)
    config = RoleConfig("fusion", {"fusion": {"members": ["depth_objects"]}})
    detector = registry.create("detector", config, ModelStore())
    rgb = np.zeros((48, 64, 3), np.uint8)
    assert len(detector.detect(rgb)) == 0  # no frame: the depth member adds nothing
    assert len(detector.detect(rgb, frame=Frame(rgb))) == 0  # a frame without depth: same
    assert set(detector.vocabulary) == {"object", "box", "cylinder", "sphere"}
