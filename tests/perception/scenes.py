"""Analytic RGB-D scenes by ray casting (numpy), with their ground truth.

Each renderer casts one ray per pixel centre (integer u, v) of a pinhole camera,
d = ((u - cx) / fx, (v - cy) / fy, 1), so the ray parameter t of a hit *is* its
depth Z. It returns a :class:`Scene`: float32 depth in metres (0 where no hit), the
object mask and the float64 hit points, from which tests compute the expected
visible-surface centroid without going through the code under test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


def rays() -> np.ndarray:
    """(H, W, 3) float64 ray directions with unit z."""
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    k = INTRINSICS
    return np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)


def rotation(rx_deg: float = 0.0, ry_deg: float = 0.0, rz_deg: float = 0.0) -> np.ndarray:
    """Rz @ Ry @ Rx for angles in degrees."""
    a, b, c = np.radians([rx_deg, ry_deg, rz_deg])
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    matrix: np.ndarray = rz @ ry @ rx
    return matrix


def _finish(t: np.ndarray, hit: np.ndarray, major: np.ndarray, normal: np.ndarray | None) -> Scene:
    d = rays()
    t = np.where(hit & (t > 0), t, np.nan)
    mask = np.isfinite(t)
    hits = d * t[..., None]
    depth = np.where(mask, t, 0.0).astype(np.float32)
    return Scene(depth, mask, hits, major / np.linalg.norm(major), normal)


def plane(centre: np.ndarray, rot: np.ndarray, half_size: tuple[float, float]) -> Scene:
    """A rectangle centred at ``centre``; rot's columns: long side, short side, normal."""
    d = rays()
    e1, e2, n = rot[:, 0], rot[:, 1], rot[:, 2]
    denom = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (centre @ n) / denom
    local = d * t[..., None] - centre
    inside = (np.abs(local @ e1) <= half_size[0]) & (np.abs(local @ e2) <= half_size[1])
    toward = -n if centre @ n > 0 else n
    return _finish(t, inside, e1, toward)


def box(centre: np.ndarray, rot: np.ndarray, half_size: tuple[float, float, float]) -> Scene:
    """An oriented box (slab method); rot's columns are the box axes, longest first."""
    d = rays() @ rot  # ray directions in the box frame
    origin = -centre @ rot  # camera centre in the box frame
    h = np.asarray(half_size)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-h - origin) / d
        t2 = (h - origin) / d
    t_near = np.nanmax(np.minimum(t1, t2), axis=-1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
    return _finish(t_near, t_near <= t_far, rot[:, int(np.argmax(h))], None)


def cylinder(centre: np.ndarray, axis: np.ndarray, radius: float, height: float) -> Scene:
    """A closed cylinder (side and caps) of ``radius`` and ``height`` metres."""
    axis = axis / np.linalg.norm(axis)
    d = rays()
    o = -centre  # camera centre relative to the cylinder centre
    d_par = d @ axis
    d_perp = d - d_par[..., None] * axis
    o_par = float(o @ axis)
    o_perp = o - o_par * axis
    a = np.einsum("...i,...i->...", d_perp, d_perp)
    b = 2 * d_perp @ o_perp
    c = float(o_perp @ o_perp) - radius**2
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side = (-b - np.sqrt(disc)) / (2 * a)
        side_ok = (disc >= 0) & (np.abs(o_par + t_side * d_par) <= height / 2)
        t_best = np.where(side_ok, t_side, np.inf)
        for cap in (-height / 2, height / 2):
            t_cap = (cap - o_par) / d_par
            radial = o_perp + t_cap[..., None] * d_perp
            cap_ok = np.einsum("...i,...i->...", radial, radial) <= radius**2
            t_best = np.where(cap_ok & (t_cap > 0) & (t_cap < t_best), t_cap, t_best)
    return _finish(t_best, np.isfinite(t_best), axis, None)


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
