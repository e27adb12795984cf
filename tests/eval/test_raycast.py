"""Ray casting against closed-form answers: depths, silhouettes, normals, windows."""

import numpy as np
import pytest

from vlaskills.eval.raycast import Primitive, cast, window
from vlaskills.types import CameraIntrinsics

K = CameraIntrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)


def _full(hits, k=K):
    depth = np.full((k.height, k.width), np.inf)
    normal = np.zeros((k.height, k.width, 3))
    v0, v1, u0, u1 = hits.window
    depth[v0:v1, u0:u1] = hits.depth
    normal[v0:v1, u0:u1] = hits.normal
    return depth, normal


def test_sphere_on_axis_has_the_closed_form_depth_and_silhouette():
    r, z = 0.05, 1.0
    depth, normal = _full(cast(Primitive("sphere", (0, 0, z), np.eye(3), (2 * r,) * 3), K))
    # the ray through the optical centre (pixel 319.5, 239.5) is between pixels: check a ray
    # near it analytically: t = (d.c - sqrt((d.c)^2 - |d|^2 (|c|^2 - r^2))) / |d|^2
    v, u = 240, 320
    d = np.array([(u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0])
    c = np.array([0, 0, z])
    t = (d @ c - np.sqrt((d @ c) ** 2 - (d @ d) * (c @ c - r * r))) / (d @ d)
    assert depth[v, u] == pytest.approx(t, abs=1e-12)
    # silhouette radius in pixels: f * r / sqrt(z^2 - r^2)
    row = np.isfinite(depth[240])
    expected = 2 * K.fx * r / np.sqrt(z * z - r * r)
    assert abs(row.sum() - expected) <= 2
    assert np.allclose(np.linalg.norm(normal[np.isfinite(depth)], axis=1), 1.0)
    assert normal[v, u] @ np.array([0, 0, -1.0]) > 0.99  # facing the camera


def test_fronto_parallel_box_face_is_flat_at_its_depth():
    depth, normal = _full(
        cast(Primitive("box", (0.02, -0.01, 0.8), np.eye(3), (0.2, 0.1, 0.06)), K)
    )
    hit = np.isfinite(depth)
    assert np.allclose(depth[hit], 0.8 - 0.03)
    assert np.allclose(normal[hit], [0, 0, -1])
    cols = np.flatnonzero(hit.any(axis=0))
    assert abs(len(cols) - 0.2 / 0.77 * K.fx) <= 2  # width in pixels at the face's depth


def test_cylinder_shows_its_side_and_the_cap_facing_the_camera():
    axis_up = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # local z → camera -y (up)
    assert np.allclose(axis_up[:, 2], [0, -1, 0])
    # entirely below the eye line: the camera looks down onto its top cap
    prim = Primitive("cylinder", (0, 0.25, 1.0), axis_up, (0.08, 0.08, 0.2))
    depth, normal = _full(cast(prim, K))
    hit = np.isfinite(depth)
    n = normal[hit]
    side = np.abs(n[:, 1]) < 1e-9
    top = np.isclose(n[:, 1], -1.0)
    assert side.any() and top.any() and (side | top).all()
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # the nearest side point is the generatrix facing the camera: depth z - r at the middle
    middle_row = int(round(K.fy * 0.25 / 0.96 + K.cy))
    assert depth[middle_row, 320] == pytest.approx(1.0 - 0.04, abs=1e-3)


def test_rectangle_and_window_cover_the_projection():
    prim = Primitive("box", (0.3, 0.2, 1.2), np.eye(3), (0.1, 0.1, 0.1))
    v0, v1, u0, u1 = window(prim, K)
    assert 0 <= v0 < v1 <= K.height and 0 <= u0 < u1 <= K.width
    hits = cast(prim, K)
    assert np.isfinite(hits.depth).sum() > 0
    # casting the whole image finds no hit outside the window
    big = Primitive("rectangle", (0, 0, 2.0), np.eye(3), (np.inf, np.inf, 0))
    depth, normal = _full(cast(big, K))
    assert np.allclose(depth, 2.0) and np.allclose(normal, [0, 0, -1])


def test_primitive_validates_its_inputs():
    with pytest.raises(ValueError, match="kind"):
        Primitive("cone", (0, 0, 1), np.eye(3), (1, 1, 1))
    with pytest.raises(ValueError, match="orthonormal"):
        Primitive("box", (0, 0, 1), np.ones((3, 3)), (1, 1, 1))
