"""Ray casting of analytic primitives (box, cylinder, sphere, rectangle) for a pinhole camera.

Everything is in the camera optical frame (REP-103: x right, y down, z forward,
metres) with the camera at the origin. One ray is cast per pixel centre
``(u, v)`` (integer coordinates, the ROS/OpenCV convention used by
:mod:`vlaskills.perception.geometry`), with direction
``d = ((u - cx) / fx, (v - cy) / fy, 1)``: the ray parameter ``t`` of a hit is
its depth ``Z`` in metres, exactly what a depth camera reports.

Each primitive is cast only over the pixels of its projected bounding box, so a
640x480 scene of ten small objects costs a few tens of milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..types import CameraIntrinsics

__all__ = ["KINDS", "Hits", "Primitive", "cast", "pixel_rays", "window"]

KINDS = ("box", "cylinder", "sphere", "rectangle")
_NEAR = 0.01  # metres: a primitive closer than this to the camera plane is cast everywhere


@dataclass(frozen=True, eq=False)
class Primitive:
    """A solid (or a rectangle) posed in the camera optical frame.

    kind: "box", "cylinder", "sphere" or "rectangle". centre: (3,) metres.
    rotation: (3, 3), its columns are the primitive's local x, y, z axes in the
    camera frame. dimensions: full sizes in metres along local x, y, z: a box's
    edges; a cylinder's (2r, 2r, height) with its axis along local z; a sphere's
    (2r, 2r, 2r); a rectangle's (width, height, 0) with its normal along local z
    (``inf`` for an unbounded plane).
    """

    kind: str
    centre: np.ndarray
    rotation: np.ndarray
    dimensions: np.ndarray

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind: expected one of {KINDS}, got {self.kind!r}")
        object.__setattr__(self, "centre", np.asarray(self.centre, np.float64).reshape(3))
        rotation = np.asarray(self.rotation, np.float64).reshape(3, 3)
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6):
            raise ValueError("rotation: expected an orthonormal 3x3 matrix")
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "dimensions", np.asarray(self.dimensions, np.float64).reshape(3))

    @property
    def axis(self) -> np.ndarray:
        """(3,) the local z axis: a cylinder's axis, a rectangle's normal."""
        return np.asarray(self.rotation[:, 2])


@dataclass(frozen=True, eq=False)
class Hits:
    """Where the rays of a pixel window hit one primitive.

    window: (v0, v1, u0, u1) pixel rows and columns (half-open). depth: (h, w)
    float64 metres, ``inf`` where the ray misses. normal: (h, w, 3) unit outward
    surface normals in the camera frame (zero where it misses).
    """

    window: tuple[int, int, int, int]
    depth: np.ndarray
    normal: np.ndarray


def pixel_rays(intrinsics: CameraIntrinsics, win: tuple[int, int, int, int]) -> np.ndarray:
    """(h, w, 3) float64 ray directions with unit z for the pixel centres of ``win``."""
    v0, v1, u0, u1 = win
    v, u = np.mgrid[v0:v1, u0:u1].astype(np.float64)
    k = intrinsics
    return np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)


def window(primitive: Primitive, intrinsics: CameraIntrinsics) -> tuple[int, int, int, int]:
    """The pixel window (v0, v1, u0, u1) that holds the primitive's projection (or all)."""
    full = (0, intrinsics.height, 0, intrinsics.width)
    half = primitive.dimensions / 2
    if primitive.kind == "rectangle" or not np.all(np.isfinite(half)):
        return full
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = primitive.centre + (signs * half) @ primitive.rotation.T
    if np.any(corners[:, 2] <= _NEAR):
        return full
    k = intrinsics
    u = k.fx * corners[:, 0] / corners[:, 2] + k.cx
    v = k.fy * corners[:, 1] / corners[:, 2] + k.cy
    u0, u1 = int(np.floor(u.min())), int(np.ceil(u.max())) + 1
    v0, v1 = int(np.floor(v.min())), int(np.ceil(v.max())) + 1
    u0, u1 = max(u0, 0), min(u1, k.width)
    v0, v1 = max(v0, 0), min(v1, k.height)
    return (v0, max(v0, v1), u0, max(u0, u1))


def cast(primitive: Primitive, intrinsics: CameraIntrinsics) -> Hits:
    """Cast the rays of the primitive's window; the nearest hit in front of the camera."""
    win = window(primitive, intrinsics)
    d = pixel_rays(intrinsics, win)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t, normal = _INTERSECT[primitive.kind](primitive, d)
    hit = np.isfinite(t) & (t > 0)
    t = np.where(hit, t, np.inf)
    normal = np.where(hit[..., None], normal, 0.0)
    return Hits(win, t, normal)


def _safe(d: np.ndarray) -> np.ndarray:
    """Directions with exact zeros nudged, so slab divisions give +-inf, never NaN."""
    return np.where(d == 0.0, 1e-300, d)


def _box(p: Primitive, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dl = _safe(d @ p.rotation)  # directions in the box frame
    ol = -p.centre @ p.rotation  # the camera centre in the box frame
    half = p.dimensions / 2
    t1, t2 = (-half - ol) / dl, (half - ol) / dl
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    t_near, t_far = near.max(axis=-1), far.min(axis=-1)
    t = np.where((t_near <= t_far) & (t_near > 0), t_near, np.inf)
    face = near.argmax(axis=-1)
    local = np.zeros(d.shape)
    sign = -np.sign(np.take_along_axis(dl, face[..., None], axis=-1))[..., 0]
    np.put_along_axis(local, face[..., None], sign[..., None], axis=-1)
    return t, local @ p.rotation.T


def _cylinder(p: Primitive, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    axis, radius, height = p.axis, p.dimensions[0] / 2, p.dimensions[2]
    o = -p.centre  # camera centre relative to the cylinder centre
    d_par = d @ axis
    d_perp = d - d_par[..., None] * axis
    o_par = float(o @ axis)
    o_perp = o - o_par * axis
    a = np.einsum("...i,...i->...", d_perp, d_perp)
    b = 2 * d_perp @ o_perp
    c = float(o_perp @ o_perp) - radius**2
    disc = b * b - 4 * a * c
    t_side = (-b - np.sqrt(disc)) / (2 * a)
    side = (disc >= 0) & (t_side > 0) & (np.abs(o_par + t_side * d_par) <= height / 2)
    t = np.where(side, t_side, np.inf)
    radial = o_perp + t_side[..., None] * d_perp
    normal = radial / np.maximum(np.linalg.norm(radial, axis=-1, keepdims=True), 1e-12)
    for cap in (-height / 2, height / 2):
        t_cap = (cap - o_par) / _safe(d_par)
        offset = o_perp + t_cap[..., None] * d_perp
        on_cap = (np.einsum("...i,...i->...", offset, offset) <= radius**2) & (t_cap > 0)
        better = on_cap & (t_cap < t)
        t = np.where(better, t_cap, t)
        normal = np.where(better[..., None], np.sign(cap) * axis, normal)
    return t, normal


def _sphere(p: Primitive, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    radius = p.dimensions[0] / 2
    c = p.centre
    a = np.einsum("...i,...i->...", d, d)
    b = d @ c
    disc = b * b - a * (float(c @ c) - radius**2)
    t = np.where(disc >= 0, (b - np.sqrt(disc)) / a, np.inf)
    normal = (d * t[..., None] - c) / radius
    return t, normal


def _rectangle(p: Primitive, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = p.axis
    t = float(p.centre @ n) / _safe(d @ n)
    local = (d * t[..., None] - p.centre) @ p.rotation
    half = p.dimensions / 2
    inside = (np.abs(local[..., 0]) <= half[0]) & (np.abs(local[..., 1]) <= half[1])
    t = np.where(inside, t, np.inf)
    facing = np.where((d @ n)[..., None] > 0, -n, n)  # the side the camera sees
    return t, np.broadcast_to(facing, d.shape)


_INTERSECT = {"box": _box, "cylinder": _cylinder, "sphere": _sphere, "rectangle": _rectangle}
