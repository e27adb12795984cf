"""Pose from mask + depth on analytic ray-cast scenes with known ground truth."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import numpy as np
import pytest

from tests.perception import scenes
from vlaskills.config import PoseConfig
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.perception.geometry import (
    backproject,
    estimate_pose,
    pca_frame,
    quaternion_to_rotation,
    robust_depth_inliers,
    rotation_to_quaternion,
    valid_depth_mask,
)
from vlaskills.types import CameraIntrinsics, Frame, Pose6D

CONFIG = PoseConfig()
EXACT_TOL_M = 5e-5  # noise-free: only float32 depth rounding separates code and truth
NOISY_TOL_M = 5e-4  # noisy, vs the exact hits of the pixels that kept a genuine reading
SURFACE_TOL_M = 3e-3  # noisy, vs the whole visible surface (20% random holes move it)

# name -> (renderer, major-axis tolerance in degrees). PCA of a visible surface is
# biased by uneven sampling: the box shows three faces, the tilted cylinder its cap.
SCENES: dict[str, tuple[Callable[[], scenes.Scene], float]] = {
    "tilted_plane": (
        lambda: scenes.plane(
            np.array([0.05, -0.02, 0.9]), scenes.rotation(35, -20, 15), (0.2, 0.1)
        ),
        1.0,
    ),
    "box": (
        lambda: scenes.box(
            np.array([-0.03, 0.02, 0.8]), scenes.rotation(25, -35, 20), (0.15, 0.06, 0.04)
        ),
        5.0,
    ),
    "upright_cylinder": (
        lambda: scenes.cylinder(np.array([0.0, 0.0, 0.7]), np.array([0.0, -1.0, 0.0]), 0.03, 0.2),
        1.0,
    ),
    "tilted_cylinder": (
        lambda: scenes.cylinder(
            np.array([0.1, 0.05, 1.2]),
            scenes.rotation(40, 0, 30) @ np.array([0, 1.0, 0]),
            0.03,
            0.2,
        ),
        6.0,
    ),
    "far_lying_cylinder": (
        lambda: scenes.cylinder(
            np.array([-0.1, 0.05, 1.5]),
            scenes.rotation(0, 60, 50) @ np.array([0, 1.0, 0]),
            0.03,
            0.2,
        ),
        1.0,
    ),
}


@functools.cache
def scene(name: str) -> scenes.Scene:
    return SCENES[name][0]()


def axis_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Sign-agnostic angle between two axes."""
    cosine = abs(float(a @ b)) / float(np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(min(1.0, cosine))))


def check_rotation(rotation: np.ndarray) -> None:
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
    assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-9)


def naive_centroid(depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Plain mean of every reading under the mask (no outlier rejection)."""
    k = scenes.INTRINSICS
    v, u = np.nonzero(mask & (depth > 0))
    z = depth[v, u].astype(np.float64)
    points = np.stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z], axis=1)
    centroid: np.ndarray = points.mean(axis=0)
    return centroid


def pose_of(frame: Frame, mask: np.ndarray, config: PoseConfig = CONFIG) -> Pose6D:
    pose = estimate_pose(frame, mask, config)
    assert isinstance(pose, Pose6D), pose
    return pose


# --- depth validity and back-projection -------------------------------------------


def test_valid_depth_mask_rejects_zero_nan_inf_and_out_of_range() -> None:
    depth = np.array([[0.0, np.nan, np.inf, -np.inf, -1.0, 0.05, 0.1, 0.5, 10.0, 10.5]], np.float32)
    got = valid_depth_mask(depth, 0.1, 10.0)
    assert got.dtype == np.bool_ and got.shape == depth.shape
    assert got.tolist() == [[False] * 6 + [True, True, True, False]]


def test_valid_depth_mask_unbounded_keeps_finite_readings_and_open_excludes_the_ends() -> None:
    depth = np.array([[0.0, np.nan, np.inf, -np.inf, -1.0, 0.05, 0.1, 0.5, 10.0, 10.5]], np.float32)
    assert valid_depth_mask(depth).tolist() == [[False] * 5 + [True] * 5]
    assert valid_depth_mask(depth, 0.5).tolist() == [[False] * 7 + [True] * 3]
    open_range = valid_depth_mask(depth, 0.1, 10.0, inclusive=False)
    assert open_range.tolist() == [[False] * 7 + [True, False, False]]


def test_backproject_pixel_centres_are_integer_coordinates() -> None:
    k = CameraIntrinsics(fx=2.0, fy=4.0, cx=1.0, cy=1.0, width=4, height=3)
    depth = np.full((3, 4), 2.0, np.float32)
    mask = np.zeros((3, 4), bool)
    mask[1, 1] = mask[1, 3] = mask[0, 1] = True
    points = backproject(depth, k, mask)  # row-major order: (1, 0), (1, 1), (3, 1)
    np.testing.assert_allclose(points, [[0.0, -0.5, 2.0], [0.0, 0.0, 2.0], [2.0, 0.0, 2.0]])


def test_backproject_reproduces_the_ray_cast_hits() -> None:
    s = scene("box")
    points = backproject(s.depth, scenes.INTRINSICS, s.mask)
    np.testing.assert_allclose(points, s.hits[s.mask], atol=1e-6)


def test_robust_depth_inliers_rejects_a_far_cluster_and_survives_mad_zero() -> None:
    z = np.full(1000, 1.0, np.float32)  # MAD = 0: a flat face on a quantised sensor
    z[:300] += np.float32(0.001)  # the next depth quantum is a genuine reading
    z[:50] = 1.6  # 5% background / flying pixels
    keep, median, sigma = robust_depth_inliers(z, 3.0)
    assert median == pytest.approx(1.0) and sigma > 0
    assert not keep[:50].any() and keep[50:].all()


# --- pose on analytic scenes --------------------------------------------------------


@pytest.mark.parametrize("name", SCENES)
def test_pose_noise_free_matches_visible_surface(name: str) -> None:
    s = scene(name)
    pose = pose_of(s.frame(), s.mask)
    rotation = quaternion_to_rotation(pose.orientation)
    check_rotation(rotation)
    position_error = np.linalg.norm(np.array(pose.position) - s.expected_centroid)
    assert position_error < EXACT_TOL_M
    assert axis_error_deg(rotation[:, 0], s.major_axis) < SCENES[name][1]
    assert float(rotation[:, 2] @ np.array(pose.position)) < 0  # minor axis faces the camera
    assert pose.points_used == int(s.mask.sum()) and pose.quality["outliers_rejected"] == 0
    assert pose.valid_depth_fraction == 1.0 and pose.frame_id == "camera_color_optical_frame"
    if s.normal is not None:  # a plane: the minor axis is its normal, residual ~ 0
        assert axis_error_deg(rotation[:, 2], s.normal) < 0.1
        assert float(rotation[:, 2] @ s.normal) > 0
        assert pose.residual < 1e-4
        np.testing.assert_allclose(pose.extents[:2], (0.4, 0.2), rtol=0.02)
    if "cylinder" in name:
        assert pose.extents[0] == pytest.approx(0.2, rel=0.05)


@pytest.mark.parametrize("name", SCENES)
def test_pose_with_noise_holes_and_flying_pixels(name: str) -> None:
    s = scene(name)
    depth, genuine = scenes.degrade(s, seed=7)
    pose = pose_of(s.frame(depth), s.mask)
    rotation = quaternion_to_rotation(pose.orientation)
    check_rotation(rotation)
    ideal = s.hits[genuine].mean(axis=0)
    error = float(np.linalg.norm(np.array(pose.position) - ideal))
    assert error < NOISY_TOL_M
    assert np.linalg.norm(np.array(pose.position) - s.expected_centroid) < SURFACE_TOL_M
    # Control: without the MAD rejection the 30 flying pixels pull the mean away.
    assert np.linalg.norm(naive_centroid(depth, s.mask) - ideal) > 2 * NOISY_TOL_M
    assert pose.quality["outliers_rejected"] >= 29
    assert pose.valid_depth_fraction == pytest.approx(0.8, abs=0.02)
    assert axis_error_deg(rotation[:, 0], s.major_axis) < SCENES[name][1]
    assert float(rotation[:, 2] @ np.array(pose.position)) < 0


def test_large_mask_subsamples_pca_but_not_the_centroid() -> None:
    s = scene("tilted_plane")  # 21550 pixels > max_points
    full = pose_of(s.frame(), s.mask)
    small = pose_of(s.frame(), s.mask, dataclasses.replace(CONFIG, max_points=1000))
    assert full.quality["pca_points"] <= CONFIG.max_points
    assert small.quality["pca_points"] <= 1000 and small.points_used == full.points_used
    np.testing.assert_allclose(small.position, full.position, atol=1e-12)
    r_full, r_small = (quaternion_to_rotation(p.orientation) for p in (full, small))
    assert all(axis_error_deg(r_full[:, i], r_small[:, i]) < 1.0 for i in range(3))
    assert float(r_full[:, 0] @ r_small[:, 0]) > 0  # same sign convention


def test_estimate_pose_is_deterministic() -> None:
    s = scene("box")
    depth, _ = scenes.degrade(s, seed=3)
    first = pose_of(s.frame(depth), s.mask)
    again = pose_of(s.frame(depth.copy()), s.mask.copy())
    assert first == again


# --- PCA frame ----------------------------------------------------------------------


def random_cloud(seed: int, n: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform box of sizes (0.3, 0.1, 0.02) m, randomly rotated, ~1 m in front."""
    rng = np.random.default_rng(seed)
    sizes = np.array([0.3, 0.1, 0.02])
    truth = quaternion_to_rotation(rng.normal(size=4))
    local = (rng.random((n, 3)) - 0.5) * sizes
    return local @ truth.T + np.array([0.1, -0.1, 1.0]), truth, sizes


@pytest.mark.parametrize("seed", range(8))
def test_pca_frame_axes_signs_extents_and_residual(seed: int) -> None:
    points, truth, sizes = random_cloud(seed)
    centroid, rotation, extents, residual = pca_frame(points)
    check_rotation(rotation)
    np.testing.assert_allclose(centroid, points.mean(axis=0))
    for i in range(3):
        assert axis_error_deg(rotation[:, i], truth[:, i]) < 2.0
    variances = ((points - centroid) @ rotation).var(axis=0)
    assert variances[0] >= variances[1] >= variances[2]
    assert float(rotation[:, 2] @ centroid) <= 0  # minor toward the camera
    assert rotation[1, 0] <= 0  # major points up in the image
    np.testing.assert_allclose(extents, sizes, rtol=0.05, atol=0.001)
    assert residual == pytest.approx(sizes[2] / np.sqrt(12), rel=0.05)  # RMS of U(-a/2, a/2)


def test_pca_frame_ignores_point_order() -> None:
    points, _, _ = random_cloud(11)
    shuffled = points[np.random.default_rng(0).permutation(len(points))]
    a, b = pca_frame(points), pca_frame(shuffled)
    np.testing.assert_allclose(a[0], b[0], atol=1e-12)
    np.testing.assert_allclose(a[1], b[1], atol=1e-9)  # same axes and signs
    np.testing.assert_allclose(a[2], b[2], atol=1e-12)
    assert a[3] == pytest.approx(b[3], abs=1e-12)


def test_pca_frame_rejects_too_few_points() -> None:
    with pytest.raises(ValueError, match="N >= 3"):
        pca_frame(np.zeros((2, 3)))


# --- quaternions --------------------------------------------------------------------


def test_quaternion_round_trip_random_rotations() -> None:
    rng = np.random.default_rng(42)
    for q in rng.normal(size=(500, 4)):
        q = q / np.linalg.norm(q)
        canonical = q if q[3] >= 0 else -q
        rotation = quaternion_to_rotation(q)
        check_rotation(rotation)
        np.testing.assert_allclose(quaternion_to_rotation(-q), rotation, atol=1e-12)
        back = np.array(rotation_to_quaternion(rotation))
        np.testing.assert_allclose(back, canonical, atol=1e-9)
        assert back[3] >= 0


def test_quaternion_matches_scipy() -> None:
    transform = pytest.importorskip("scipy.spatial.transform")
    rotations = transform.Rotation.random(100, random_state=5)
    for matrix, expected in zip(rotations.as_matrix(), rotations.as_quat(), strict=True):
        got = np.array(rotation_to_quaternion(matrix))
        assert abs(float(got @ expected)) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize(
    ("rotation", "expected"),
    [
        (np.eye(3), (0.0, 0.0, 0.0, 1.0)),
        (np.diag([1.0, -1.0, -1.0]), (1.0, 0.0, 0.0, 0.0)),  # half turns: qw = 0, so the
        (np.diag([-1.0, 1.0, -1.0]), (0.0, 1.0, 0.0, 0.0)),  # first non-zero is positive
        (np.diag([-1.0, -1.0, 1.0]), (0.0, 0.0, 1.0, 0.0)),
        (np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]]), (0.5**0.5, 0.5**0.5, 0.0, 0.0)),
        (np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, -1]]), (0.5**0.5, -(0.5**0.5), 0.0, 0.0)),
        (scenes.rotation(0, 0, 90), (0.0, 0.0, 0.5**0.5, 0.5**0.5)),
        (scenes.rotation(179.999, 0, 0), (1.0, 0.0, 0.0, 8.7e-6)),
    ],
)
def test_rotation_to_quaternion_special_cases(
    rotation: np.ndarray, expected: tuple[float, ...]
) -> None:
    np.testing.assert_allclose(rotation_to_quaternion(rotation), expected, atol=1e-6)


def test_quaternion_to_rotation_rejects_zero() -> None:
    with pytest.raises(ValueError, match="non-zero norm"):
        quaternion_to_rotation((0.0, 0.0, 0.0, 0.0))


# --- failures -----------------------------------------------------------------------


def _frame(depth: np.ndarray | None, intrinsics: bool = True) -> Frame:
    rgb = np.zeros((scenes.HEIGHT, scenes.WIDTH, 3), np.uint8)
    return Frame(rgb, depth, scenes.INTRINSICS if intrinsics else None)


def _tiny_fraction_depth() -> np.ndarray:
    depth = np.zeros((scenes.HEIGHT, scenes.WIDTH), np.float32)
    depth[100:300, 100:300].flat[::50] = 1.0  # 2% of the mask, 800 points
    return depth


def _box_mask(size: int = 200) -> np.ndarray:
    mask = np.zeros((scenes.HEIGHT, scenes.WIDTH), bool)
    mask[100 : 100 + size, 100 : 100 + size] = True
    return mask


FULL = np.ones((scenes.HEIGHT, scenes.WIDTH), np.float32)


@pytest.mark.parametrize(
    ("frame", "mask", "code", "message"),
    [
        (_frame(None), _box_mask(), FailureCode.NO_DEPTH, "no depth"),
        (_frame(None, intrinsics=False), _box_mask(), FailureCode.NO_DEPTH, "no depth"),
        (_frame(FULL, intrinsics=False), _box_mask(), FailureCode.NO_CAMERA_INFO, "intrinsics"),
        (_frame(np.zeros_like(FULL)), _box_mask(), FailureCode.DEPTH_INVALID, "only 0%"),
        (_frame(np.full_like(FULL, np.nan)), _box_mask(), FailureCode.DEPTH_INVALID, "only 0%"),
        (_frame(np.full_like(FULL, np.inf)), _box_mask(), FailureCode.DEPTH_INVALID, "only 0%"),
        (_frame(FULL * 25.0), _box_mask(), FailureCode.OUT_OF_RANGE, "beyond the 10.0 m"),
        (_frame(_tiny_fraction_depth()), _box_mask(), FailureCode.DEPTH_INVALID, "only 2%"),
        (_frame(FULL), _box_mask(size=5), FailureCode.DEPTH_INVALID, "only 25 points"),
        (_frame(FULL), _box_mask(size=0), FailureCode.INVALID_INPUT, "empty"),
    ],
    ids=[
        "no_depth",
        "no_depth_no_intrinsics",
        "no_intrinsics",
        "all_zero",
        "all_nan",
        "all_inf",
        "out_of_range",
        "tiny_valid_fraction",
        "too_few_points",
        "empty_mask",
    ],
)
def test_failures(frame: Frame, mask: np.ndarray, code: FailureCode, message: str) -> None:
    result = estimate_pose(frame, mask, CONFIG)
    assert isinstance(result, SkillFailure)
    assert result.code is code
    assert message in result.message
    assert result.hints
    if code is FailureCode.DEPTH_INVALID:
        assert result.evidence["mask_pixels"] == int(mask.sum())
        fraction = result.evidence["valid_depth_fraction"]
        assert fraction == pytest.approx(result.evidence["valid_points"] / mask.sum(), abs=1e-4)
        if fraction < CONFIG.min_valid_fraction:
            closer = result.hints[0]
            assert closer.action == "move_camera" and closer.args == {"how": "closer"}
            assert f"only {fraction:.0%} of the object's pixels have depth" in closer.text


def test_mask_of_the_wrong_shape_is_a_bug() -> None:
    with pytest.raises(ValueError, match="mask: expected shape"):
        estimate_pose(_frame(FULL), np.ones((10, 10), bool), CONFIG)
