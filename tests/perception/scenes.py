"""Analytic RGB-D scenes for the geometry tests, with their ground truth.

The package's ray caster (:mod:`vlaskills.eval.raycast`) casts one ray per
pixel centre (integer u, v), d = ((u - cx) / fx, (v - cy) / fy, 1), so the ray
parameter t of a hit *is* its depth Z. Each scene holds float32 depth in metres (0
where no hit), the object mask and the float64 hit points, from which tests compute the expected
visible-surface centroid without going through the code under test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlaskills.eval.raycast import Primitive, cast, pixel_rays
from vlaskills.types import CameraIntrinsics, Frame

WIDTH, HEIGHT = 640, 480
INTRINSICS = CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=WIDTH, height=HEIGHT)


@dataclass(frozen=True)
class Scene:
    depth: np.ndarray  # (H, W) float32 metres, 0 = no hit
    mask: np.ndarray  # (H, W) bool, pixels whose ray hits the object
    hits: np.ndarray  # (H, W, 3) float64 hit points (NaN where no hit), camera frame
    major_axis: np.ndarray  # (3,) unit vector, the object's true long axis
    normal: np.ndarray | None = None  # (3,) unit vector for planes, toward the camera

    @property
    def expected_centroid(self) -> np.ndarray:
        """Mean of the exact hit points over the mask: the visible-surface centroid."""
        centroid: np.ndarray = self.hits[self.mask].mean(axis=0)
        return centroid

    def frame(self, depth: np.ndarray | None = None) -> Frame:
        rgb = np.zeros((HEIGHT, WIDTH, 3), dtype=np.uint8)
        return Frame(rgb, self.depth if depth is None else depth, INTRINSICS)


def rotation(rx_deg: float = 0.0, ry_deg: float = 0.0, rz_deg: float = 0.0) -> np.ndarray:
    """Rz @ Ry @ Rx for angles in degrees."""
    a, b, c = np.radians([rx_deg, ry_deg, rz_deg])
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    matrix: np.ndarray = rz @ ry @ rx
    return matrix


def _scene(primitive: Primitive, major: np.ndarray, normal: np.ndarray | None = None) -> Scene:
    """Cast ``primitive`` with the package's ray caster and lay its hits into a full frame."""
    cast_hits = cast(primitive, INTRINSICS)
    v0, v1, u0, u1 = cast_hits.window
    t = np.full((HEIGHT, WIDTH), np.nan)
    t[v0:v1, u0:u1] = np.where(np.isfinite(cast_hits.depth), cast_hits.depth, np.nan)
    mask = np.isfinite(t)
    hits = pixel_rays(INTRINSICS, (0, HEIGHT, 0, WIDTH)) * t[..., None]
    depth = np.where(mask, t, 0.0).astype(np.float32)
    return Scene(depth, mask, hits, major / np.linalg.norm(major), normal)


def plane(centre: np.ndarray, rot: np.ndarray, half_size: tuple[float, float]) -> Scene:
    """A rectangle centred at ``centre``; rot's columns: long side, short side, normal."""
    n = rot[:, 2]
    toward = -n if centre @ n > 0 else n
    dims = (2 * half_size[0], 2 * half_size[1], 0.0)
    return _scene(Primitive("rectangle", centre, rot, np.array(dims)), rot[:, 0], toward)


def box(centre: np.ndarray, rot: np.ndarray, half_size: tuple[float, float, float]) -> Scene:
    """An oriented box; rot's columns are the box axes, longest first."""
    h = np.asarray(half_size)
    return _scene(Primitive("box", centre, rot, 2 * h), rot[:, int(np.argmax(h))])


def cylinder(centre: np.ndarray, axis: np.ndarray, radius: float, height: float) -> Scene:
    """A closed cylinder (side and caps) of ``radius`` and ``height`` metres."""
    axis = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    frame = np.column_stack([x, np.cross(axis, x), axis])  # local z along the axis
    dims = np.array([2 * radius, 2 * radius, height])
    return _scene(Primitive("cylinder", centre, frame, dims), axis)


def degrade(
    scene: Scene,
    seed: int,
    sigma_at_1m: float = 0.0015,
    drop: float = 0.2,
    flying: int = 30,
) -> tuple[np.ndarray, np.ndarray]:
    """Noisy depth: Gaussian sigma = sigma_at_1m * Z^2, ``drop`` of the pixels set to 0,
    and ``flying`` mask pixels moved 0.3-1.0 m behind the surface (flying pixels).

    Returns (depth float32, (H, W) bool ``genuine``: mask pixels that kept a reading
    and are not flying pixels, over which the hit points give the ideal centroid).
    """
    rng = np.random.default_rng(seed)
    z = scene.depth.astype(np.float64)
    noisy = z + rng.normal(0.0, 1.0, z.shape) * sigma_at_1m * z**2
    noisy[rng.random(z.shape) < drop] = 0.0
    noisy[~scene.mask] = 0.0
    genuine = scene.mask & (noisy > 0)
    outliers = rng.choice(np.flatnonzero(genuine), size=flying, replace=False)
    noisy.reshape(-1)[outliers] += rng.uniform(0.3, 1.0, size=flying)
    genuine.reshape(-1)[outliers] = False
    return noisy.astype(np.float32), genuine
