"""Support surfaces, off-surface clusters and shape fits on generated and real depth.

Generated scenes (vlaskills.eval.scenes) know the camera pose, so the table's true
normal is known; the Middlebury 2014 frame is real ground-truth depth of a garage
whose shelf fronts are flush with the cardboard boxes on them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vlaskills.eval import centre as eval_centre
from vlaskills.eval.dataset import load_frame_dir
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.perception import solids
from vlaskills.perception.clusters import ClusterParams, find_clusters
from vlaskills.perception.geometry import quaternion_to_rotation
from vlaskills.perception.shapes import (
    ShapeParams,
    classify_shape,
    classify_shapes,
    cuboid_residuals,
)
from vlaskills.perception.support import (
    SupportParams,
    depth_noise_at_1m,
    find_supports,
    pixel_rays,
)

ROOT = Path(__file__).resolve().parents[2]
SHAPE_OF = {"cup": "cylinder", "bottle": "cylinder", "box": "box", "apple": "sphere"}


def _true_up(case) -> np.ndarray:
    """The world's up in the camera frame, from the scene's camera rotation override."""
    (item,) = [o for o in case.overrides if o.startswith("frames.camera_rotation=")]
    quaternion = [float(v) for v in item.split("=", 1)[1].strip("[]").split(",")]
    return quaternion_to_rotation(quaternion).T @ np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def tabletop():
    spec = SceneSpec("tabletop", seed=3, clutter="medium", noise=("none", "realistic", "heavy"))
    return {case.tags["noise"]: case for case in generate_scene(spec)}


@pytest.mark.parametrize("noise", ["none", "realistic", "heavy"])
def test_the_table_is_found_with_its_true_normal(tabletop, noise):
    case = tabletop[noise]
    frame = case.frame
    surfaces = find_supports(frame.depth, frame.intrinsics)
    # the largest horizontal one (under heavy noise the wall shows more area than the
    # table between its objects)
    table = max((s for s in surfaces if s.kind == "horizontal"), key=lambda s: s.area_m2)
    up = _true_up(case)
    angle = math.degrees(math.acos(min(1.0, abs(float(table.normal @ up)))))
    print(noise, "table normal off by", round(angle, 2), "deg; area", round(table.area_m2, 2))
    assert table.kind == "horizontal" and angle < 1.5
    # objects stand off it: the band (1 cm + 3 sigma(z)) takes only their bottom
    limit = {"none": 0.1, "realistic": 0.15, "heavy": 0.3}[noise]
    for truth in case.objects:
        on_table = np.count_nonzero(truth.mask & table.mask) / np.count_nonzero(truth.mask)
        assert on_table < limit, (truth.label, on_table)


@pytest.mark.parametrize(("noise", "sigma_at_1m"), [("none", 0.0), ("realistic", 0.0025)])
def test_the_depth_noise_is_measured(tabletop, noise, sigma_at_1m):
    frame = tabletop[noise].frame
    measured = depth_noise_at_1m(frame.depth, frame.depth > 0)
    plane = max(find_supports(frame.depth, frame.intrinsics), key=lambda s: s.area_m2)
    print(noise, "image", measured, "table", plane.noise_at_1m_m)
    assert measured == pytest.approx(sigma_at_1m, abs=0.0008)
    assert plane.noise_at_1m_m == pytest.approx(sigma_at_1m, abs=0.0008)


def test_a_shelf_front_flush_with_its_boxes_is_no_wall():
    case = load_frame_dir(ROOT / "eval" / "real" / "middlebury")
    frame = case.frame
    surfaces = find_supports(frame.depth, frame.intrinsics)
    assert any(s.kind == "horizontal" and s.area_m2 > 1.0 for s in surfaces)  # the floor
    taken = np.zeros(frame.depth.shape, bool)
    for s in surfaces:
        taken |= s.mask
    for truth in case.objects:
        if truth.id in (1, 2, 3, 4):  # the cardboard boxes
            x1, y1, x2, y2 = (int(v) for v in truth.bbox)
            assert taken[y1:y2, x1:x2].mean() < 0.2, truth.id


def test_one_cluster_per_visible_object(tabletop):
    case = tabletop["none"]
    frame = case.frame
    rays = pixel_rays(frame.intrinsics, *frame.depth.shape)
    surfaces = find_supports(frame.depth, frame.intrinsics, rays=rays)
    free = frame.depth > 0
    for s in surfaces:
        free &= ~s.mask
    clusters = find_clusters(frame.depth, free, rays, focal=frame.intrinsics.fx)
    for truth in case.objects:
        if truth.occlusion > 0.3:
            continue
        overlaps = []
        for c in clusters:
            mask = np.zeros(frame.depth.size, bool)
            mask[c.pixels] = True
            mask = mask.reshape(frame.depth.shape)
            inter = np.count_nonzero(mask & truth.mask)
            overlaps.append(inter / np.count_nonzero(mask | truth.mask))
        assert max(overlaps) >= 0.7, (truth.label, max(overlaps))
        assert sum(o >= 0.2 for o in overlaps) == 1, truth.label  # not split in parts


def test_shapes_of_the_true_visible_surfaces(tabletop):
    """Exact depth of each object's labelled mask (noisy masks keep flying pixels at the
    silhouette that the clusters leave out: the detector's scene test covers noise)."""
    noise = "none"
    case = tabletop[noise]
    frame, k = case.frame, case.frame.intrinsics
    up = _true_up(case)
    right = 0
    visible = [t for t in case.objects if t.occlusion <= 0.3]
    for truth in visible:
        v, u = np.nonzero(truth.mask & (frame.depth > 0))
        z = frame.depth[v, u].astype(np.float64)
        points = np.column_stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z])
        estimate = classify_shape(points, up=up)
        right += estimate.shape == SHAPE_OF[truth.label]
        print(noise, truth.label, estimate.shape, estimate.shares)
    assert len(visible) >= 4 and right == len(visible)


def _same_estimate(a, b) -> bool:
    return (
        a.shape == b.shape
        and a.score == b.score
        and a.shares == b.shares
        and all(
            np.array_equal(x, y)
            for x, y in ((a.centre, b.centre), (a.size, b.size), (a.axes, b.axes))
        )
    )


@pytest.mark.parametrize("with_up", [True, False])
def test_a_batch_of_clouds_gets_the_answers_each_gets_alone(tabletop, with_up):
    """Clouds of different sizes (padding), too few points, and realistic noise in one
    batch: every fit stays within its own cloud."""
    case = tabletop["realistic"]
    frame, k = case.frame, case.frame.intrinsics
    up = _true_up(case) if with_up else None
    clouds = []
    for truth in case.objects:
        v, u = np.nonzero(truth.mask & (frame.depth > 0))
        z = frame.depth[v, u].astype(np.float64)
        clouds.append(np.column_stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z]))
    clouds += [clouds[0][:40], clouds[1][:12], clouds[-1][::7]]  # few points; too few; sparse
    sizes = sorted({len(c[:: -(-len(c) // 300)]) for c in clouds})  # as subsampled
    assert len(sizes) >= 4 and sizes[0] < ShapeParams().min_points
    alone = [classify_shape(c, up=up, noise_at_1m=0.0025) for c in clouds]
    together = classify_shapes(clouds, up=up, noise_at_1m=0.0025)
    assert [e.shape for e in together] == [e.shape for e in alone]
    assert all(_same_estimate(a, b) for a, b in zip(alone, together, strict=True))
    assert together[len(case.objects) + 1].shape == "object"  # 12 points: not fitted
    assert {e.shape for e in together} >= {"box", "cylinder", "object"}
    assert classify_shapes([], up=up) == []


def test_a_cuboid_surface_has_zero_residual():
    axes = np.eye(3)
    size = np.array([0.2, 0.1, 0.05])
    on_faces = np.array([[0.1, 0.0, 0.0], [0.0, -0.05, 0.01], [0.03, 0.02, 0.025]])
    assert np.allclose(cuboid_residuals(on_faces, np.zeros(3), axes, size), 0)
    inside_and_out = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]])
    assert np.allclose(cuboid_residuals(inside_and_out, np.zeros(3), axes, size), [0.025, 0.1])


def test_the_eval_centres_use_the_moved_fits():
    assert eval_centre.fit_centre is solids.fit_centre
    assert eval_centre.ShapeFit is solids.ShapeFit


@pytest.mark.parametrize(
    ("params", "field", "value"),
    [
        (SupportParams, "band_m", 0.0),
        (SupportParams, "max_behind_share", 1.5),
        (SupportParams, "iterations", 0),
        (ClusterParams, "max_incidence_deg", 90.0),
        (ClusterParams, "min_pixels", 0),
        (ShapeParams, "min_share", 2.0),
        (ShapeParams, "band_m", float("nan")),
    ],
)
def test_parameters_outside_their_range_are_refused(params, field, value):
    with pytest.raises(ValueError, match=f"^{field}: expected"):
        params(**{field: value})
