"""Shape-aware centres: exact on exact depth, robust to the visible cap, None when unsure."""

import numpy as np
import pytest

from vlaskills.config import PoseConfig
from vlaskills.eval.raycast import Primitive
from vlaskills.eval.render import Light, Material, render
from vlaskills.perception.centre import fit_centre, surface_points
from vlaskills.types import CameraIntrinsics, Frame

K = CameraIntrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)


def _look_down(degrees):
    """Local z (the axis) pointing up (-y) and tilted towards the camera by ``degrees``."""
    a = np.radians(degrees)
    up = np.array([0.0, -np.cos(a), -np.sin(a)])
    x = np.array([1.0, 0.0, 0.0])
    return np.column_stack([x, np.cross(up, x), up])


def _frame(prim):
    scene = render([(prim, Material((0.5, 0.2, 0.2)))], K, Light(), np.random.default_rng(0))
    frame = Frame(scene.rgb, scene.depth.astype(np.float32), K)
    return frame, scene.mask(0)


@pytest.mark.parametrize("tilt", [0, 30])
def test_cylinder_centre_and_axis_from_exact_depth(tilt):
    prim = Primitive("cylinder", (0.05, 0.05, 0.9), _look_down(tilt), (0.08, 0.08, 0.22))
    frame, mask = _frame(prim)
    fit = fit_centre(surface_points(frame, mask, PoseConfig()), "cylinder")
    assert fit is not None
    assert np.linalg.norm(fit.centre - prim.centre) < 0.002
    assert fit.radius == pytest.approx(0.04, abs=0.001)
    assert abs(abs(float(fit.axis @ prim.axis)) - 1) < 1e-4
    # the visible-surface centroid is ~3 cm in front: the fit is what a grasp needs
    centroid = surface_points(frame, mask, PoseConfig()).mean(axis=0)
    assert np.linalg.norm(centroid - prim.centre) > 0.02


def test_sphere_centre_from_exact_and_noisy_depth():
    prim = Primitive("sphere", (-0.1, 0.05, 1.1), np.eye(3), (0.09,) * 3)
    frame, mask = _frame(prim)
    points = surface_points(frame, mask, PoseConfig())
    fit = fit_centre(points, "sphere")
    assert np.linalg.norm(fit.centre - prim.centre) < 1e-4 and fit.radius == pytest.approx(
        0.045, abs=1e-4
    )
    noisy = points + np.random.default_rng(0).normal(0, 0.002, points.shape) * [0, 0, 1]
    assert np.linalg.norm(fit_centre(noisy, "sphere").centre - prim.centre) < 0.006


def test_no_fit_for_boxes_or_too_few_points():
    points = np.random.default_rng(0).random((500, 3))
    assert fit_centre(points, "box") is None
    assert fit_centre(points[:10], "sphere") is None
