"""Shape-aware object centres from the visible surface: cylinder and sphere fits.

:func:`vlaskills.perception.geometry.estimate_pose` reports the centroid of the
*visible surface*, which lies in front of a solid's volumetric centre (for a
cylinder seen side-on by about pi/4 of its radius, for a sphere by 2/3 of it).
Given the object's shape class (from its label: cups and bottles are cylinders,
fruit spheres), the fits of :mod:`vlaskills.perception.solids` recover the centre from the same
masked depth:

- sphere: algebraic least squares ``|p|^2 = 2 c.p + (r^2 - |c|^2)``, refit once
  without points off the sphere by more than 3 robust sigmas;
- cylinder: nonlinear least squares of ``distance(p, axis) - r`` over the axis
  direction, a point on it and the radius (soft-L1 loss, so cap points act as
  outliers), started from each principal axis of the points; the centre is the
  axis point midway between the extreme axial coordinates (the 1st and 99th
  percentiles of the side's points), so a cylinder in full view gets its true
  mid-height. A soft-L1 fit is started from each principal axis and the one
  with the smallest truncated cost is refit twice on the points within 3 robust sigmas of the
  side, so the cap (seen from above) does not pull the radius in.

Points are metres in the camera optical frame. The depth filter is the one
estimate_pose uses (valid range, median +- max(k sigma, half the width)).
"""

from __future__ import annotations

import numpy as np

from ..config import PoseConfig
from ..perception.geometry import backproject, robust_depth_inliers, valid_depth_mask
from ..perception.solids import MIN_FIT_POINTS, ShapeFit, fit_centre
from ..types import Frame

__all__ = ["ShapeFit", "fit_centre", "surface_points"]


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
