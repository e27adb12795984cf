"""The ``depth`` segmenter takes the scene's supports out of each box.

A table seen at 45 degrees with a box and a can (rendered with the eval's ray caster,
exact depth, the labelled boxes): the table runs under both objects at their own depth,
so a depth band around the box's centre takes table pixels and moves the box's pose
by more than a centimetre; with the supports out, the pose is the visible surface's.
Generated scenes under sensor-like depth, the Middlebury shelf boxes against the
depth_objects detector's masks, and the fallbacks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vlaskills.config import PoseConfig
from vlaskills.eval.dataset import load_frame_dir
from vlaskills.eval.noise import NOISE_PRESETS, apply_noise
from vlaskills.eval.raycast import Primitive
from vlaskills.eval.render import Light, Material, render
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.perception.geometry import backproject, estimate_pose
from vlaskills.perception_plugins.classic_segmenters import DepthSegmenter, DepthSegmenterParams
from vlaskills.types import CameraIntrinsics, Frame

ROOT = Path(__file__).resolve().parents[2]
K = CameraIntrinsics(615.0, 615.0, 319.5, 239.5, 640, 480)
POSE = PoseConfig()


def _yaw(t: float) -> np.ndarray:
    return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])


@pytest.fixture(scope="module")
def table():
    """(rendering, frame, [box, can] labelled boxes): a camera 0.75 m from the table
    centre pitched down 45 degrees; world z up, the table top at z = 0."""
    a = np.radians(45.0)
    forward = np.array([0.0, np.cos(a), -np.sin(a)])
    right = np.array([1.0, 0.0, 0.0])
    rotation = np.column_stack([right, np.cross(forward, right), forward])  # camera in world
    position = -forward * 0.75 + np.array([0.0, 0.0, 0.05])

    def place(kind, centre, dims, rot):
        return Primitive(kind, rotation.T @ (np.asarray(centre) - position), rotation.T @ rot, dims)

    wall, flat = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]), np.eye(3)
    brown, red = Material((0.55, 0.35, 0.2)), Material((0.7, 0.1, 0.1), 0.5)
    wood, paint = Material((0.62, 0.45, 0.3)), Material((0.8, 0.8, 0.7))
    items = [
        (place("box", (-0.09, 0.0, 0.04), (0.16, 0.10, 0.08), _yaw(0.4)), brown),
        (place("cylinder", (0.10, 0.03, 0.06), (0.066, 0.066, 0.12), flat), red),
        (place("box", (0.0, 0.1, -0.02), (1.2, 0.9, 0.04), flat), wood),  # the table top
        (place("rectangle", (0.0, 0.8, 0.0), (np.inf, np.inf, 0.0), wall), paint),
    ]
    scene = render(items, K, Light(), np.random.default_rng(0))
    boxes = []
    for i in (0, 1):
        v, u = np.nonzero(scene.mask(i))
        boxes.append([u.min(), v.min(), u.max() + 1, v.max() + 1])
    return scene, Frame(scene.rgb, scene.depth.astype(np.float32), K), np.array(boxes, np.float32)


def _errors(scene, frame, boxes, masks):
    """[(pose error to the true visible-surface centroid in mm, mask IoU)] per object."""
    out = []
    for i, mask in enumerate(masks):
        truth = scene.mask(i)
        visible = backproject(scene.depth, K, truth).mean(axis=0)
        pose = estimate_pose(frame, mask, POSE)
        error = float(np.linalg.norm(np.subtract(pose.position, visible))) * 1000
        out.append((error, float((mask & truth).sum() / (mask | truth).sum())))
    return out


def test_on_an_oblique_table_the_pose_is_the_visible_surface(table):
    scene, frame, boxes = table
    masks = DepthSegmenter(DepthSegmenterParams()).segment(frame, boxes)
    (box_error, box_iou), (can_error, can_iou) = _errors(scene, frame, boxes, masks)
    print(f"supports out: box {box_error:.2f} mm IoU {box_iou:.3f}, can {can_error:.2f} mm "
          f"IoU {can_iou:.3f}")  # fmt: skip
    assert box_error <= 2.0 and can_error <= 2.0
    assert box_iou >= 0.95 and can_iou >= 0.95
    assert not (masks[0] & scene.mask(2)).any()  # no table pixel


def test_without_the_supports_the_table_joins_the_box(table):
    """The depth band alone (the segmenter before supports): the measured failure."""
    scene, frame, boxes = table
    masks = DepthSegmenter(DepthSegmenterParams(supports=False)).segment(frame, boxes)
    (box_error, _), _ = _errors(scene, frame, boxes, masks)
    print(f"depth band alone: box {box_error:.1f} mm")
    assert box_error > 5.0 and (masks[0] & scene.mask(2)).sum() > 1000


@pytest.mark.model
def test_as_close_as_the_learned_mask(table, perception):
    """At least as close as u2netp (the default segmenter) on the same boxes (here the
    brown box on the brown table misleads its saliency: about 30 mm)."""
    scene, frame, boxes = table
    learned = perception.segmenter
    learned.load()
    ours = _errors(
        scene, frame, boxes, DepthSegmenter(DepthSegmenterParams()).segment(frame, boxes)
    )
    theirs = _errors(scene, frame, boxes, learned.segment(frame, boxes))
    print(
        "depth vs u2netp (mm):",
        [(round(a[0], 2), round(b[0], 2)) for a, b in zip(ours, theirs, strict=True)],
    )
    for (error, _), (reference, _) in zip(ours, theirs, strict=True):
        assert error <= max(2.0, reference + 1.0)


def test_sensor_like_depth_on_the_table(table):
    scene, frame, boxes = table
    depth = apply_noise(NOISE_PRESETS["realistic"], scene, K, np.random.default_rng(1))
    noisy = Frame(frame.rgb, depth, K)
    masks = DepthSegmenter(DepthSegmenterParams()).segment(noisy, boxes)
    for error, iou in _errors(scene, noisy, boxes, masks):
        assert error <= 4.0 and iou >= 0.85


def test_generated_scenes_under_sensor_like_depth():
    """Dark objects keep about half their readings: the missing ones bridge, not split."""
    ious = []
    segmenter = DepthSegmenter(DepthSegmenterParams())
    for layout, seed in (("tabletop", 2), ("shelf", 1)):
        (case,) = generate_scene(SceneSpec(layout, seed, "medium", noise=("realistic",), queries=0))
        objects = [o for o in case.objects if (o.occlusion or 0.0) <= 0.3]
        masks = segmenter.segment(case.frame, np.array([o.bbox for o in objects], np.float32))
        ious += [
            float((m & o.mask).sum() / (m | o.mask).sum())
            for o, m in zip(objects, masks, strict=True)
        ]
    print("generated IoUs:", [round(v, 2) for v in ious])
    assert min(ious) >= 0.6 and np.median(ious) >= 0.85


def test_middlebury_boxes_agree_with_the_depth_objects_masks():
    from vlaskills.perception_plugins.depth_objects import DepthObjectDetector

    case = load_frame_dir(ROOT / "eval" / "real" / "middlebury")
    found = DepthObjectDetector().detect(case.frame.rgb, frame=case.frame)
    cardboard = [o for o in case.objects if o.id in (1, 2, 3, 4)]
    masks = DepthSegmenter(DepthSegmenterParams()).segment(
        case.frame, np.array([o.bbox for o in cardboard], np.float32)
    )
    agreement = []
    for truth, mask in zip(cardboard, masks, strict=True):
        overlap = [_box_iou(found.xyxy[i], truth.bbox) for i in range(len(found))]
        theirs = found.masks[int(np.argmax(overlap))]
        agreement.append(float((mask & theirs).sum() / (mask | theirs).sum()))
    print("Middlebury boxes, mask IoU with depth_objects:", [round(v, 3) for v in agreement])
    assert min(agreement) >= 0.7


def _box_iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - ix * iy
    return ix * iy / union


def test_no_depth_gives_empty_masks_and_boxes_are_clipped(table):
    _, frame, boxes = table
    segmenter = DepthSegmenter(DepthSegmenterParams())
    assert not segmenter.segment(Frame(frame.rgb), boxes).any()
    outside = np.array([[-50, -50, 700, 600], [700, 500, 800, 600]], np.float32)
    masks = segmenter.segment(frame, outside)
    assert masks.shape == (2, 480, 640) and not masks[1].any()


def test_without_intrinsics_the_depth_band_is_used(table):
    _, frame, boxes = table
    bare = Frame(frame.rgb, frame.depth)
    masks = DepthSegmenter(DepthSegmenterParams()).segment(bare, boxes)
    band = DepthSegmenter(DepthSegmenterParams(supports=False)).segment(frame, boxes)
    np.testing.assert_array_equal(masks, band)
