"""register_depth: depth from its own camera onto the colour pixels (pure numpy, no ROS).

Truth comes from the scene: tests/sources/rgbd_scene.py renders the colour camera's
exact depth and the depth camera's own half-resolution image, each from its own pose.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.sources.rgbd_scene import (
    COLOR_K,
    DEPTH_K,
    DEPTH_TO_COLOR,
    half_resolution,
    render_views,
    transform_matrix,
)
from vlaskills.sources.registration import register_depth
from vlaskills.types import CameraIntrinsics


@pytest.fixture(scope="module")
def views():
    return render_views()


def test_same_camera_is_the_identity_and_holes_stay_holes():
    k = CameraIntrinsics(100.0, 100.0, 31.5, 23.5, 64, 48)
    depth = np.random.default_rng(0).uniform(0.5, 2.0, (48, 64)).astype(np.float32)
    depth[10:14, 20:30] = 0.0
    depth[30, 5] = np.nan
    depth[31, 6] = np.inf
    out = register_depth(depth, k, k)
    expected = np.where(np.isfinite(depth), depth, 0.0)
    assert out.dtype == np.float32 and out.shape == (48, 64)
    np.testing.assert_array_equal(out, expected)


def test_half_resolution_plane_fills_every_colour_pixel():
    """A fronto-parallel plane: each depth pixel covers its 2x2 colour pixels, no gaps."""
    depth = np.full((DEPTH_K.height, DEPTH_K.width), 1.25, np.float32)
    out = register_depth(depth, DEPTH_K, COLOR_K)
    assert out.shape == (COLOR_K.height, COLOR_K.width)
    assert np.all(out == np.float32(1.25))


def test_one_pixel_gaps_on_a_slope_are_closed_but_not_across_a_depth_edge():
    """A plane slanted in depth, half resolution, from 25 mm to the side: neighbouring
    depth pixels' rectangles (each at its own depth) leave one-pixel gaps between them;
    they are closed with their neighbours' mean, and nothing else changes."""
    u = np.mgrid[0 : DEPTH_K.height, 0 : DEPTH_K.width][1].astype(np.float32)
    depth = (0.8 + 0.004 * u).astype(np.float32)  # 0.8 m on the left, ~2 m on the right
    shift = transform_matrix(np.eye(3), (-0.025, 0.0, 0.0))
    raw = register_depth(depth, DEPTH_K, COLOR_K, shift, close_gaps=False)
    closed = register_depth(depth, DEPTH_K, COLOR_K, shift)
    inner = (slice(2, -2), slice(2, -12))  # the offset leaves the right border empty
    assert np.count_nonzero(raw[inner] == 0) > 100  # the gaps are there without step 5
    assert np.count_nonzero(closed[inner] == 0) == 0
    changed = raw != closed
    assert np.all(raw[changed] == 0)  # holes only
    rows, cols = np.nonzero(changed[inner])
    rows, cols = rows + 2, cols + 2
    between = 0.5 * (raw[rows, cols - 1] + raw[rows, cols + 1])
    np.testing.assert_allclose(closed[rows, cols], between, rtol=1e-6)
    # a one-pixel hole between a foreground (1 m) and a background (2 m) reading stays
    edge = np.zeros((5, 5), np.float32)
    edge[:, :2], edge[:, 3:] = 1.0, 2.0
    k = CameraIntrinsics(10.0, 10.0, 2.0, 2.0, 5, 5)
    assert np.all(register_depth(edge, k, k)[:, 2] == 0)


def test_nearest_surface_wins():
    """Two depth pixels land on one colour pixel (a depth camera 10 cm to the left): the
    nearer one (1 m) is kept, the farther (2 m) one it hides is not."""
    k = CameraIntrinsics(100.0, 100.0, 31.5, 23.5, 64, 48)
    shift = transform_matrix(np.eye(3), (0.1, 0.0, 0.0))  # colour u = depth u + 10 / z
    depth = np.zeros((48, 64), np.float32)
    depth[20, 20] = 1.0  # → colour column 30
    depth[20, 25] = 2.0  # → colour column 30 too
    out = register_depth(depth, k, k, shift)
    assert out[20, 30] == pytest.approx(1.0)
    assert np.count_nonzero(out) == 1


def test_offset_half_resolution_depth_matches_the_colour_cameras_depth(views):
    out = register_depth(views.depth, DEPTH_K, COLOR_K, DEPTH_TO_COLOR)
    truth = views.registered
    both = (out > 0) & (truth > 0)
    error = np.abs(out[both] - truth[both])
    missing = (truth > 0) & (out == 0)
    extra = (truth == 0) & (out > 0)
    print(
        f"median |error| {np.median(error) * 1000:.2f} mm, "
        f"p99 {np.percentile(error, 99) * 1000:.1f} mm, "
        f"holes {missing.mean():.4f}, extra {extra.mean():.4f}"
    )
    assert np.median(error) < 0.002
    assert np.percentile(error, 95) < 0.005  # larger only on the box's silhouette
    assert missing.mean() < 0.03  # the depth camera's shadow beside the box, and the border
    assert extra.mean() < 0.001


def test_a_missing_region_of_depth_stays_a_hole(views):
    depth = views.depth.copy()
    depth[100:140, 150:200] = 0.0  # a sensor dropout in the middle of the table
    out = register_depth(depth, DEPTH_K, COLOR_K, DEPTH_TO_COLOR)
    full = register_depth(views.depth, DEPTH_K, COLOR_K, DEPTH_TO_COLOR)
    lost = (full > 0) & (out == 0)
    # the dropout's 40 x 50 depth pixels cover about 4 x 2000 colour pixels, all left empty
    assert 7000 < np.count_nonzero(lost) < 9000
    assert np.array_equal(out[out > 0], full[out > 0])  # nothing else moved


@pytest.mark.parametrize(
    ("depth", "k", "extrinsic", "message"),
    [
        (np.zeros((10, 10), np.float32), DEPTH_K, None, "expected a 320x240 image"),
        (np.zeros((240, 320, 1), np.float32), DEPTH_K, None, "expected a 320x240 image"),
        (np.zeros((240, 320), np.float32), DEPTH_K, np.eye(3), "4x4"),
        (np.zeros((240, 320), np.float32), DEPTH_K, np.diag([2.0, 1, 1, 1]), "rigid"),
    ],
)
def test_bad_arguments_raise(depth, k, extrinsic, message):
    with pytest.raises(ValueError, match=message):
        register_depth(depth, k, COLOR_K, extrinsic)


def test_half_resolution_intrinsics_keep_pixel_centres():
    k = half_resolution(COLOR_K)
    # colour pixel centres 0 and 1 straddle depth pixel 0's centre
    assert (k.cx, k.cy, k.fx) == (159.5, 119.5, 262.5)


def test_time_at_640x480_colour_and_320x240_depth(views):
    """Not a speed claim (the machine is shared): printed, with a generous bound."""
    register_depth(views.depth, DEPTH_K, COLOR_K, DEPTH_TO_COLOR)
    spent = []
    for _ in range(7):
        start = time.perf_counter()
        register_depth(views.depth, DEPTH_K, COLOR_K, DEPTH_TO_COLOR)
        spent.append(time.perf_counter() - start)
    print(f"register_depth 320x240 → 640x480: median {np.median(spent) * 1000:.1f} ms")
    assert np.median(spent) < 1.0
