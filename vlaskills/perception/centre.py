"""Shape-aware object centres: a pose's position moved from the visible surface to the solid.

:func:`.geometry.estimate_pose` reports the centroid of the *visible surface*, which
lies in front of a solid's volumetric centre (for a cylinder seen side-on by about
pi/4 of its radius, for a sphere by 2/3 of it, for a box by half its depth). Given the
object's solid ("cylinder", "sphere", "box"), :func:`shape_centre` recovers the centre
from the same masked depth and returns the pose with that position; the visible-surface
centroid stays in ``pose.centre.surface_centroid``.

- cylinder: the axis from :func:`.solids.fit_cylinder` (snapped to ``up`` when within
  ``UPRIGHT_DEG`` of it: a standing cup), then the circle across the axis fixed by the
  *mask's* silhouette, which depth holes at grazing edges do not shrink: the two
  extreme rays of the mask, projected along the axis, are the circle's tangents, so
  the centre lies on their bisector at a distance D with radius D sin(half angle);
  each side point gives D exactly (the far root of |p - D b| = D sin a), their median
  after one trim is the answer. The centre is midway along the side's axial extent.
  When that circle does not hold, the free fit's is tried, then the surface centroid
  stays; a diameter more than ``MAX_WIDTH_RATIO`` off the points' width across the axis
  (a mask bleeding past the object) does not hold.
- sphere: :func:`.solids.fit_sphere`; its radius must match the mask's angular radius
  seen from the fitted centre (``size_tolerance``).
- box: :func:`.shapes.classify_shape` with the scene's up; only a cuboid answer counts.

A fit holds when its points lie on it as depth noise alone would put them (median
|residual| at most ``MAX_RESIDUAL_SIGMAS`` depth sigmas, measured around the mask) and
it keeps ``MIN_SHARE`` of them within tolerance. Every fallback says why
(``PoseCentre.fallback``). Points are metres in the camera optical frame; ``up`` is a
unit vector in it (None: unknown).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..config import PoseConfig
from ..types import Frame, Pose6D, PoseCentre
from .geometry import MAD_TO_SIGMA, backproject, robust_depth_inliers, valid_depth_mask
from .solids import MIN_FIT_POINTS, ShapeFit, _basis, fit_centre, fit_cylinder, fit_sphere

__all__ = [
    "CENTRE_OF_SHAPE",
    "LABEL_SHAPES",
    "MIN_SHARE",
    "SHAPES",
    "ShapeFit",
    "fit_centre",
    "shape_centre",
    "silhouette_cylinder",
    "surface_points",
]

SHAPES = ("cylinder", "sphere", "box")
CENTRE_OF_SHAPE = {"cylinder": "cylinder_axis", "sphere": "sphere_centre", "box": "box_centre"}
# Labels the WordNet links do not make a kind of a solid although the thing nearly always
# is one (the label mapping answers first: cups, mugs, bottles, cans, balls, boxes).
LABEL_SHAPES = {
    "apple": "sphere",
    "orange": "sphere",
    "vase": "cylinder",
    "book": "box",
    "suitcase": "box",
}
MIN_SHARE = 0.6  # a fit holding fewer of the points (within tolerance) is not the solid
# A fitted solid's points lie off it by depth noise alone: the median |residual| of the right
# solid is 0.67 sigma (Gaussian); on generated scenes at 2.5 mm (1 m) the right one read
# 0.5-0.8 sigma, a box taken for a cylinder or a sphere 0.9-7.
MAX_RESIDUAL_SIGMAS = 1.0
_SIGMA_FLOOR_M = 0.0005  # exact depth still has pixel-grid residuals
_FORM_SHARE = 0.02  # real solids deviate from the ideal (a mug's taper): 2 % of the radius
UPRIGHT_DEG = 15.0  # a cylinder axis this close to up stands on its base: snap it
MAX_WIDTH_RATIO = 1.3  # a cylinder's diameter is within this factor of the points' width
SIZE_TOLERANCE = 0.35  # a sphere's diameter within this fraction of the mask's outline
_BAND_M = 0.003  # the points' tolerance floor (metres); 3 depth sigmas are added to it
_SOFT_L1_M = 0.003  # the free cylinder fit's residual scale (as the eval measured it)


def surface_points(frame: Frame, mask: np.ndarray, config: PoseConfig) -> np.ndarray:
    """(N, 3) the masked depth points estimate_pose keeps (valid, depth-consistent)."""
    assert frame.depth is not None and frame.intrinsics is not None
    valid = np.asarray(mask, bool) & valid_depth_mask(
        frame.depth, config.min_depth, config.max_depth
    )
    points = backproject(frame.depth, frame.intrinsics, valid)
    if len(points) < MIN_FIT_POINTS:
        return points
    v, u = np.nonzero(valid)
    span = max(int(u.max() - u.min()), int(v.max() - v.min())) + 1
    band = 0.5 * span / min(frame.intrinsics.fx, frame.intrinsics.fy)
    keep, _, _ = robust_depth_inliers(points[:, 2], config.outlier_mad_k, band)
    return np.asarray(points[keep])


def _edge_rays(frame: Frame, mask: np.ndarray) -> np.ndarray:
    """(M, 3) rays (x/z, y/z, 1) through the outer edges of the mask's boundary pixels.

    A boundary pixel's centre is inside the silhouette and its outside neighbour's is
    not: the true edge lies half a pixel out on average, at the pixel's edge.
    """
    import cv2

    assert frame.intrinsics is not None
    m = np.asarray(mask, np.uint8)
    inner = cv2.erode(m, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    v, u = np.nonzero(m.astype(bool) & ~inner.astype(bool))
    k = frame.intrinsics
    du = np.array([-0.5, 0.5, 0.0, 0.0])
    dv = np.array([0.0, 0.0, -0.5, 0.5])
    x = ((u[:, None] + du) - k.cx) / k.fx
    y = ((v[:, None] + dv) - k.cy) / k.fy
    return np.column_stack([x.ravel(), y.ravel(), np.ones(x.size)])


def _noise_near(frame: Frame, mask: np.ndarray) -> float:
    """The depth sigma at 1 m (metres) measured in the mask's box, capped at 1 cm."""
    from .support import depth_noise_at_1m

    assert frame.depth is not None
    v, u = np.nonzero(mask)
    if len(v) == 0:
        return 0.0
    crop = frame.depth[v.min() : v.max() + 1, u.min() : u.max() + 1]
    valid = np.isfinite(crop) & (crop > 0)
    return min(depth_noise_at_1m(crop, valid), 0.01)


def _tolerance(points: np.ndarray, noise_at_1m: float) -> np.ndarray:
    return np.asarray(_BAND_M + 3.0 * noise_at_1m * points[:, 2] ** 2)


def _closed_cylinder(points: np.ndarray, fit: ShapeFit, tol: np.ndarray) -> np.ndarray:
    """(N,) distance (metres) of each point to the closed cylinder: a cap seen from above
    lies on it, not inside the circle. Its half length: the side's axial extent."""
    assert fit.axis is not None
    d = points - fit.centre
    t = d @ fit.axis
    side = np.linalg.norm(d - np.outer(t, fit.axis), axis=1) - fit.radius
    on_side = np.abs(side) <= tol
    half = float(np.percentile(np.abs(t[on_side]), 99)) if on_side.sum() >= 3 else 0.0
    caps = np.abs(t) - half
    worst = np.maximum(side, caps)
    outside = np.hypot(np.maximum(side, 0), np.maximum(caps, 0))
    return np.asarray(np.where(worst > 0, outside, -worst))


def _judge(
    residual: np.ndarray, points: np.ndarray, tol: np.ndarray, radius: float, noise: float
) -> tuple[float, str]:
    """(share of points within tolerance, "" or why the fit is not the solid)."""
    share = float(np.mean(np.abs(residual) <= tol))
    z = float(np.median(points[:, 2]))
    sigma = math.sqrt((noise * z * z) ** 2 + _SIGMA_FLOOR_M**2 + (_FORM_SHARE * radius) ** 2)
    ratio = float(np.median(np.abs(residual))) / sigma
    if ratio > MAX_RESIDUAL_SIGMAS:
        return share, (
            f"the points lie {ratio:.1f} depth sigmas off the fitted surface (median; "
            f"at most {MAX_RESIDUAL_SIGMAS:.1f} for the solid itself)"
        )
    if share < MIN_SHARE:
        return share, f"the fit holds {share:.0%} of the points (need {MIN_SHARE:.0%})"
    return share, ""


def silhouette_cylinder(
    points: np.ndarray, rays: np.ndarray, axis: np.ndarray, tolerance: np.ndarray
) -> tuple[ShapeFit, float] | None:
    """The cylinder along ``axis`` tangent to the silhouette ``rays`` through ``points``.

    points: (N, 3) visible surface, metres; rays: (M, 3) through the silhouette's edge;
    axis: (3,) unit; tolerance: (N,) metres. Returns (fit, share of points within
    tolerance of its side) or None when the geometry is degenerate (the camera looks
    along the axis, or no point lies in front of the circle).
    """
    e1, e2 = _basis(axis)
    q = np.column_stack([rays @ e1, rays @ e2])  # rays across the axis, from the camera
    keep = np.linalg.norm(q, axis=1) > 1e-9
    if keep.sum() < 4:
        return None
    q = q[keep]
    ref = np.array([points.mean(axis=0) @ e1, points.mean(axis=0) @ e2])
    ref /= max(float(np.linalg.norm(ref)), 1e-12)
    angle = np.arctan2(ref[0] * q[:, 1] - ref[1] * q[:, 0], q @ ref)  # signed, about ref
    lo, hi = np.percentile(angle, (0.5, 99.5))
    half = (hi - lo) / 2
    if not 1e-4 < half < math.radians(60):
        return None
    mid = (hi + lo) / 2
    c, s = math.cos(mid), math.sin(mid)
    b = np.array([c * ref[0] - s * ref[1], s * ref[0] + c * ref[1]])  # the bisector
    sin_a = math.sin(half)
    p = np.column_stack([points @ e1, points @ e2])
    pb = p @ b
    disc = pb * pb - (1 - sin_a**2) * np.einsum("ij,ij->i", p, p)
    ok = disc >= 0
    if ok.sum() < MIN_FIT_POINTS:
        return None
    d_each = (pb[ok] + np.sqrt(disc[ok])) / (1 - sin_a**2)  # the far root: p on the near arc
    distance = float(np.median(d_each))
    for _ in range(2):  # trim cap points (inside the disc) and strays, re-take the median
        residual = np.linalg.norm(p - distance * b, axis=1) - distance * sin_a
        sigma = MAD_TO_SIGMA * float(np.median(np.abs(residual))) + 1e-6
        side = ok & (np.abs(residual) <= np.maximum(3 * sigma, tolerance))
        if side.sum() < MIN_FIT_POINTS:
            return None
        d_side = (pb[side] + np.sqrt(disc[side])) / (1 - sin_a**2)
        distance = float(np.median(d_side))
    radius = distance * sin_a
    residual = np.linalg.norm(p - distance * b, axis=1) - radius
    on_side = np.abs(residual) <= tolerance
    t = points[on_side] @ axis if on_side.sum() >= MIN_FIT_POINTS else points @ axis
    low, high = np.percentile(t, (1.0, 99.0))
    centre = distance * (b[0] * e1 + b[1] * e2) + axis * (low + high) / 2
    rms = float(np.sqrt(np.mean(residual[on_side] ** 2))) if on_side.any() else 0.0
    return ShapeFit(centre, radius, axis, rms), float(np.mean(on_side))


def _cylinder(
    frame: Frame,
    mask: np.ndarray,
    points: np.ndarray,
    up: np.ndarray | None,
    tol: np.ndarray,
    noise: float,
) -> tuple[ShapeFit | None, float, str]:
    free = fit_cylinder(points, _SOFT_L1_M)
    axis = None if free is None else free.axis
    upright = math.cos(math.radians(UPRIGHT_DEG))
    if up is not None and (axis is None or abs(float(axis @ up)) >= upright):
        axis = up  # standing on its base (or no free axis: assume it stands)
    if axis is None:
        return None, 0.0, "no cylinder fits the points"
    fitted = silhouette_cylinder(points, _edge_rays(frame, mask), axis, tol)
    rejected: list[tuple[ShapeFit, float, str]] = []
    for fit in (None if fitted is None else fitted[0], free):  # the silhouette's first
        if fit is None or fit.axis is None:
            continue
        residual = _closed_cylinder(points, fit, tol)
        share, why = _judge(residual, points, tol, fit.radius, noise)
        why = why or _width_mismatch(points, fit)
        if not why:
            return fit, share, ""
        rejected.append((fit, share, why))
    if not rejected:
        return None, 0.0, "no cylinder fits the points"
    return rejected[0]  # why the first (the silhouette's) did not hold


def _width_mismatch(points: np.ndarray, fit: ShapeFit) -> str:
    """Empty when the diameter matches the points' width across the axis as seen, else why.

    Seen side-on, depth points span a little less than the diameter (the grazing edges
    keep fewer readings: 1.05-1.16 times on generated scenes); a mask that bleeds past
    the object widens the silhouette, not the points.
    """
    assert fit.axis is not None
    view = fit.centre / max(float(np.linalg.norm(fit.centre)), 1e-9)
    across = np.cross(fit.axis, view)
    norm = float(np.linalg.norm(across))
    if norm < 0.5:  # looking along the axis: every width is a diameter, none is measured
        return ""
    low, high = np.percentile(points @ (across / norm), (1.0, 99.0))
    width = float(high - low)
    ratio = 2 * fit.radius / max(width, 1e-9)
    if not 1 / MAX_WIDTH_RATIO <= ratio <= MAX_WIDTH_RATIO:
        return (
            f"the cylinder's diameter {2 * fit.radius * 1000:.0f} mm does not match the "
            f"{width * 1000:.0f} mm the points span across it"
        )
    return ""


def _sphere(
    frame: Frame, mask: np.ndarray, points: np.ndarray, tol: np.ndarray, noise: float
) -> tuple[ShapeFit | None, float, str]:
    fit = fit_sphere(points)
    if fit is None:
        return None, 0.0, "no sphere fits the points"
    residual = np.linalg.norm(points - fit.centre, axis=1) - fit.radius
    rays = _edge_rays(frame, mask)
    toward = fit.centre / max(float(np.linalg.norm(fit.centre)), 1e-9)
    cos = (rays @ toward) / np.linalg.norm(rays, axis=1)
    seen = float(np.linalg.norm(fit.centre)) * math.sin(
        math.acos(float(np.clip(np.percentile(cos, 1.0), -1.0, 1.0)))
    )  # the radius the outline gives, seen from the fitted centre's distance
    share, why = _judge(residual, points, tol, fit.radius, noise)
    if abs(fit.radius - seen) > SIZE_TOLERANCE * seen:
        why = (
            f"the sphere's radius {fit.radius * 1000:.0f} mm does not match the outline's "
            f"{seen * 1000:.0f} mm"
        )
    return fit, share, why


def _box(
    points: np.ndarray, up: np.ndarray | None, noise_at_1m: float
) -> tuple[ShapeFit | None, float, str]:
    from .shapes import ShapeParams, classify_shape

    estimate = classify_shape(points, ShapeParams(band_m=_BAND_M), up=up, noise_at_1m=noise_at_1m)
    share = float(estimate.shares.get("box", 0.0))
    if estimate.shape != "box":
        return None, share, f"the points fit a {estimate.shape} better than a box"
    return ShapeFit(np.asarray(estimate.centre, float), 0.0), share, ""


def shape_centre(
    frame: Frame,
    mask: np.ndarray,
    pose: Pose6D,
    shape: str,
    config: PoseConfig,
    *,
    up: np.ndarray | None = None,
    source: str = "label",
    noise_at_1m: float | None = None,
) -> Pose6D:
    """``pose`` (of the visible surface under ``mask``) with the centre of its ``shape``.

    shape: "cylinder", "sphere" or "box" (anything else: the surface centroid, said so).
    up: unit (3,) in the camera frame, or None. noise_at_1m: the depth sigma at 1 m
    (metres) widening the tolerance of a point on the fitted surface (None: measured
    around the mask, :func:`.support.depth_noise_at_1m`). The returned pose
    keeps orientation and extents; ``pose.centre`` says which centre ``position`` is.
    """
    surface = PoseCentre("surface_centroid", pose.position)
    if shape not in SHAPES:
        return replace(pose, centre=surface)
    tried = PoseCentre("surface_centroid", pose.position, shape, source)
    points = surface_points(frame, mask, config)
    if len(points) < MIN_FIT_POINTS:
        return replace(pose, centre=replace(tried, fallback=f"only {len(points)} points"))
    up_vector = None if up is None else np.asarray(up, float) / np.linalg.norm(up)
    if noise_at_1m is None:
        noise_at_1m = _noise_near(frame, mask)
    tol = _tolerance(points, noise_at_1m)
    if shape == "cylinder":
        fit, share, why = _cylinder(frame, mask, points, up_vector, tol, noise_at_1m)
    elif shape == "sphere":
        fit, share, why = _sphere(frame, mask, points, tol, noise_at_1m)
    else:
        fit, share, why = _box(points, up_vector, noise_at_1m)
    if fit is None or why:
        fallback = replace(
            tried,
            radius=0.0 if fit is None else fit.radius,
            rms=0.0 if fit is None else fit.rms,
            share=share,
            fallback=why,
        )
        return replace(pose, centre=fallback)
    centre = (float(fit.centre[0]), float(fit.centre[1]), float(fit.centre[2]))
    used = PoseCentre(
        CENTRE_OF_SHAPE[shape], pose.position, shape, source, fit.radius, fit.rms, share
    )
    return replace(pose, position=centre, centre=used)
