"""Cylinder and sphere fits to points on an object's visible surface.

:func:`vlaskills.perception.geometry.estimate_pose` reports the centroid of the
*visible surface*, which lies in front of a solid's volumetric centre (for a
cylinder seen side-on by about pi/4 of its radius, for a sphere by 2/3 of it).
These fits recover the solid from the same points:

- sphere: algebraic least squares ``|p|^2 = 2 c.p + (r^2 - |c|^2)``, refit once
  without points off the sphere by more than 3 robust sigmas;
- cylinder: nonlinear least squares (:mod:`.levenberg_marquardt`) of
  ``distance(p, axis) - r`` over the axis direction, a point on it and the radius
  (soft-L1 loss, so cap points act as outliers), started from each principal axis
  of the points; the one with the smallest truncated cost is refit on the points
  within 2.5 robust sigmas of the side, so the cap (seen from above) does not pull
  the radius in. The centre is the axis point midway between the extreme axial
  coordinates (the 1st and 99th percentiles of the side's points), so a cylinder in
  full view gets its true mid-height.

Points are (N, 3) metres in the camera optical frame. Used by the shape-aware
centres of ``localize_pose`` and the eval (:mod:`.centre`) and by the class-agnostic
shape classifier (:mod:`.shapes`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from .geometry import MAD_TO_SIGMA
from .levenberg_marquardt import levenberg_marquardt

__all__ = ["MIN_FIT_POINTS", "ShapeFit", "fit_centre", "fit_cylinder", "fit_sphere"]

_AXIAL_PERCENTILES = (1.0, 99.0)
_MIN_POINTS = 30
MIN_FIT_POINTS = _MIN_POINTS  # fewer points than this: no fit
_MAX_FIT_POINTS = 800
_MIN_BAND_M = 0.0005  # inlier band floor: exact depth has a zero MAD


@dataclass(frozen=True)
class ShapeFit:
    """A fitted solid: centre (3,) metres, radius metres, axis (3,) unit (cylinders only)."""

    centre: np.ndarray
    radius: float
    axis: np.ndarray | None = None
    rms: float = 0.0  # metres, RMS radial residual of the inliers


def fit_sphere(points: np.ndarray) -> ShapeFit | None:
    """A sphere through (N, 3) points (robust algebraic fit), or None for too few inliers."""
    keep = np.ones(len(points), dtype=bool)
    centre, radius = np.zeros(3), 0.0
    for _ in range(2):
        p = points[keep]
        a = np.column_stack([2 * p, np.ones(len(p))])
        b = np.einsum("ij,ij->i", p, p)
        solution, *_ = np.linalg.lstsq(a, b, rcond=None)
        centre = solution[:3]
        radius = float(np.sqrt(max(solution[3] + centre @ centre, 0.0)))
        residual = np.linalg.norm(points - centre, axis=1) - radius
        sigma = 1.4826 * float(np.median(np.abs(residual))) + 1e-6
        keep = np.abs(residual) <= 3 * sigma
        if keep.sum() < _MIN_POINTS:
            return None
    rms = float(np.sqrt(np.mean(residual[keep] ** 2)))
    return ShapeFit(centre, radius, None, rms)


def _circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Kåsa algebraic circle fit of (N, 2) points: centre (2,), radius."""
    a = np.column_stack([2 * xy, np.ones(len(xy))])
    b = np.einsum("ij,ij->i", xy, xy)
    solution, *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = solution[:2]
    return centre, float(np.sqrt(max(solution[2] + centre @ centre, 1e-12)))


def _basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


class _CylinderModel:
    """Residuals (and their Jacobian) of points to a cylinder near an initial axis ``guess``.

    In the frame (e1, e2, guess) around the points' mean, the axis passes through
    (x0, y0, 0) with direction (alpha, beta, 1); parameters (x0, y0, alpha, beta, r).
    """

    def __init__(self, points: np.ndarray, guess: np.ndarray) -> None:
        self.mean = points.mean(axis=0)
        self.e1, self.e2 = _basis(guess)
        self.guess = guess
        self.local = (points - self.mean) @ np.column_stack([self.e1, self.e2, guess])

    def start(self) -> np.ndarray:
        centre_2d, radius = _circle(self.local[:, :2])
        return np.array([centre_2d[0], centre_2d[1], 0.0, 0.0, radius])

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(axis (3,) unit, a point on the axis (3,), radius) in the camera frame."""
        axis = x[2] * self.e1 + x[3] * self.e2 + self.guess
        return axis / np.linalg.norm(axis), self.mean + x[0] * self.e1 + x[1] * self.e2, float(x[4])

    def _parts(self, x: np.ndarray, subset: np.ndarray | None) -> tuple[np.ndarray, ...]:
        q = self.local if subset is None else self.local[subset]
        w = q - np.array([x[0], x[1], 0.0])
        d = np.array([x[2], x[3], 1.0])
        norm2 = float(d @ d)
        along = w @ d
        rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", w, w) - along**2 / norm2, 1e-18))
        return w, along, rho, np.asarray(norm2)

    def residuals(self, x: np.ndarray, subset: np.ndarray | None = None) -> np.ndarray:
        return np.asarray(self._parts(x, subset)[2] - x[4])

    def jacobian(self, x: np.ndarray, subset: np.ndarray | None = None) -> np.ndarray:
        w, along, rho, norm2 = self._parts(x, subset)
        jac = np.empty((len(rho), 5))
        jac[:, 0] = (-w[:, 0] + along * x[2] / norm2) / rho
        jac[:, 1] = (-w[:, 1] + along * x[3] / norm2) / rho
        jac[:, 2] = (-along * w[:, 0] / norm2 + x[2] * along**2 / norm2**2) / rho
        jac[:, 3] = (-along * w[:, 1] / norm2 + x[3] * along**2 / norm2**2) / rho
        jac[:, 4] = -1.0
        return jac


def fit_cylinder(all_points: np.ndarray, scale: float) -> ShapeFit | None:
    """A cylinder through (N, 3) points; ``scale``: metres, the soft-L1 residual scale."""
    stride = -(-len(all_points) // _MAX_FIT_POINTS)
    points = all_points[::stride]  # a deterministic subsample keeps the fit to milliseconds
    centred = points - points.mean(axis=0)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    starts = []
    for guess in vectors.T:  # a robust fit from each principal axis; keep the best
        model = _CylinderModel(points, guess)
        x = levenberg_marquardt(
            model.residuals, model.jacobian, model.start(), max_evals=30, scale=scale
        )
        cost = float(np.sum(np.minimum(model.residuals(x) ** 2, (3 * scale) ** 2)))  # truncated
        starts.append((cost, model, x))
    _, model, x = min(starts, key=lambda s: s[0])
    for _ in range(3):  # refit on the points that lie on the side (cap points are off it)
        residual = model.residuals(x)
        sigma = MAD_TO_SIGMA * float(np.median(np.abs(residual)))
        inliers = np.abs(residual) <= 2.5 * sigma + _MIN_BAND_M
        if inliers.sum() < _MIN_POINTS:
            return None
        x = levenberg_marquardt(
            partial(model.residuals, subset=inliers),
            partial(model.jacobian, subset=inliers),
            x,
            max_evals=10,
        )
    axis, origin, radius = model.unpack(x)
    residual = model.residuals(x)
    inliers = np.abs(residual) <= 3 * scale
    if not 0.0 < radius < 1.0 or inliers.sum() < _MIN_POINTS:
        return None
    # the side alone spans the full height, with an even spread along the axis
    t = (points[inliers] - origin) @ axis
    low, high = np.percentile(t, _AXIAL_PERCENTILES)
    rms = float(np.sqrt(np.mean(residual[inliers] ** 2)))
    return ShapeFit(origin + axis * (low + high) / 2, radius, axis, rms)


def fit_centre(points: np.ndarray, shape: str, noise_scale: float = 0.003) -> ShapeFit | None:
    """The centre of a ``shape`` ("cylinder" | "sphere") through (N, 3) points, or None.

    noise_scale: metres, the residual below which a point counts as on the surface
    (the soft-L1 scale of the cylinder fit). None for other shapes, too few points or
    a fit that does not converge to a plausible radius.
    """
    if len(points) < _MIN_POINTS:
        return None
    if shape == "sphere":
        return fit_sphere(points)
    if shape == "cylinder":
        return fit_cylinder(points, noise_scale)
    return None
