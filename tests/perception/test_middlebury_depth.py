"""Pose on a real RGB-D frame: the Middlebury 2014 "motorcycle" pair shipped with scikit-image.

Ground-truth disparity becomes metric depth with the calibration from the
``skimage.data.stereo_motorcycle`` docstring: Z = f * baseline / (disparity + doffs).
The scene is a garage: a motorcycle ~2.3 m away in front of a steel shelf ~3.6 m
away holding cardboard boxes and a red bin. Boxes below are (x1, y1, x2, y2)
pixels of the 741x500 left image, labelled by eye (x2, y2 exclusive).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from vlaskills.config import PoseConfig
from vlaskills.perception.geometry import estimate_pose, quaternion_to_rotation
from vlaskills.types import CameraIntrinsics, Frame, Pose6D

data = pytest.importorskip("skimage.data")

F_PX, CX, CY = 994.978, 311.193, 254.877
DOFFS_PX, BASELINE_MM = 31.086, 193.001

# The large cardboard box on the top shelf, right of the motorcycle's left mirror:
# an inner part of its front face (the face spans about x 528-590, y 32-98).
TOP_SHELF_BOX = (540, 40, 585, 90)
SHELF_OBJECTS = {
    "top_shelf_box": TOP_SHELF_BOX,
    "bottom_shelf_box": (622, 195, 675, 265),  # cardboard box, bottom shelf, right
    "red_bin": (575, 192, 612, 245),  # the red bin's right part, beside the fork
}
FUEL_TANK = (380, 170, 450, 215)  # the motorcycle's red fuel tank, with its badge


@functools.cache
def frame() -> Frame:
    left, _right, disparity = data.stereo_motorcycle()
    finite = np.isfinite(disparity)
    depth_mm = F_PX * BASELINE_MM / (np.where(finite, disparity, 0.0) + DOFFS_PX)
    depth = np.where(finite, depth_mm / 1000.0, 0.0).astype(np.float32)
    height, width = depth.shape
    return Frame(left, depth, CameraIntrinsics(F_PX, F_PX, CX, CY, width, height))


def box_mask(box: tuple[int, int, int, int]) -> np.ndarray:
    x1, y1, x2, y2 = box
    mask = np.zeros((frame().height, frame().width), bool)
    mask[y1:y2, x1:x2] = True
    return mask


def pose_in(box: tuple[int, int, int, int]) -> Pose6D:
    pose = estimate_pose(frame(), box_mask(box), PoseConfig())
    assert isinstance(pose, Pose6D), pose
    return pose


def plain_robust_centroid(box: tuple[int, int, int, int], k: float = 3.0) -> np.ndarray:
    """Written out independently: finite disparity -> depth, median +- k 1.4826 MAD, mean."""
    x1, y1, x2, y2 = box
    disparity = data.stereo_motorcycle()[2][y1:y2, x1:x2].astype(np.float64)
    v, u = np.mgrid[y1:y2, x1:x2]
    ok = np.isfinite(disparity)
    z = F_PX * BASELINE_MM / (disparity[ok] + DOFFS_PX) / 1000.0
    u, v = u[ok], v[ok]
    median = np.median(z)
    mad = np.median(np.abs(z - median))
    inlier = np.abs(z - median) <= k * 1.4826 * mad
    z, u, v = z[inlier], u[inlier], v[inlier]
    return np.array([np.mean((u - CX) * z / F_PX), np.mean((v - CY) * z / F_PX), np.mean(z)])


def test_top_shelf_box_centroid_matches_independent_computation() -> None:
    pose = pose_in(TOP_SHELF_BOX)
    expected = plain_robust_centroid(TOP_SHELF_BOX)
    assert np.linalg.norm(np.array(pose.position) - expected) < 0.002  # observed < 0.1 mm
    # Observed: (0.910, -0.690, 3.609) m, up and right of the optical axis.
    assert 3.4 < pose.position[2] < 3.8
    assert pose.position[0] > 0.5 and pose.position[1] < -0.4
    assert pose.valid_depth_fraction > 0.95


def test_top_shelf_box_face_is_a_plane_facing_the_camera() -> None:
    pose = pose_in(TOP_SHELF_BOX)
    rotation = quaternion_to_rotation(pose.orientation)
    x1, y1, x2, y2 = TOP_SHELF_BOX
    z = pose.position[2]
    # The labelled patch is 50 px tall and 45 px wide: the major axis is vertical
    # and the extents are the patch's size in metres (observed 0.183 x 0.162 m).
    assert abs(rotation[1, 0]) > 0.9 and rotation[1, 0] < 0  # major points up
    np.testing.assert_allclose(
        pose.extents[:2], ((y2 - y1) * z / F_PX, (x2 - x1) * z / F_PX), rtol=0.1
    )
    assert pose.residual < 0.005  # flat cardboard: observed 0.7 mm RMS off-plane
    view = -np.array(pose.position) / np.linalg.norm(pose.position)
    assert np.degrees(np.arccos(rotation[:, 2] @ view)) < 20  # observed 9 degrees


@pytest.mark.parametrize("name", SHELF_OBJECTS)
def test_shelf_objects_are_at_plausible_distances(name: str) -> None:
    pose = pose_in(SHELF_OBJECTS[name])
    assert 3.0 < pose.position[2] < 4.5  # observed 3.61-3.73 m
    assert 3.0 < pose.quality["depth_median_m"] < 4.5
    assert np.linalg.norm(pose.position) < 5.0


def test_motorcycle_is_in_front_of_the_shelf() -> None:
    tank = pose_in(FUEL_TANK)
    assert 1.5 < tank.position[2] < 3.0  # observed 2.28 m
    shelf = min(pose_in(box).position[2] for box in SHELF_OBJECTS.values())
    assert shelf - tank.position[2] > 1.0
