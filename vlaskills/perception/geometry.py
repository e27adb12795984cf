"""3D geometry for pose from mask + depth: back-projection, robust filtering, PCA frames.

Conventions (see :mod:`vlaskills.types`): depth is HxW float32 metres (0, NaN and
inf mean "no reading"); points are metres in the camera optical frame (REP-103:
x right, y down, z forward); quaternions are ``(qx, qy, qz, qw)``.

Pixel convention: pixel ``(u, v)`` = (column, row) has its centre at the integer
coordinates ``(u, v)``, the convention of ROS CameraInfo and OpenCV, so with
``cx = (W - 1) / 2`` the optical axis passes through the middle of the image.

Pure numpy. :func:`estimate_pose` indexes the masked pixels once and works on
those (no full-image float temporaries): about 2-3 ms for a 640x480 mask covering
a quarter of the image on a 2-core CPU.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..config import PoseConfig
from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..types import CameraIntrinsics, Frame, Pose6D

__all__ = [
    "backproject",
    "estimate_pose",
    "pca_frame",
    "pixel_points",
    "quaternion_to_rotation",
    "robust_depth_inliers",
    "rotation_to_quaternion",
    "valid_depth_mask",
]

MAD_TO_SIGMA = 1.4826  # MAD of a Gaussian times this is its standard deviation
# Floor on the robust depth sigma: a flat, fronto-parallel face on a quantised
# sensor has MAD = 0, and a zero band would drop every reading off the median.
MIN_DEPTH_SIGMA_M = 0.002
# Extents are the 2nd-98th percentile spread divided by 0.96, so a uniformly
# sampled face gives its full width while up to 2% stray points per end are ignored.
_EXTENT_PERCENTILES = (2.0, 98.0)
_EXTENT_SCALE = 1.0 / 0.96
# The visible depth relief of a roughly convex object is at most about half its
# width across (a cylinder or sphere seen side-on: exactly half).
_RELIEF_PER_WIDTH = 0.5


def valid_depth_mask(
    depth: np.ndarray,
    min_depth: float = 0.0,
    max_depth: float | None = None,
    *,
    inclusive: bool = True,
) -> np.ndarray:
    """Bool, depth's shape: True where ``depth`` (metres) is a reading in [min_depth, max_depth].

    0, negative, NaN and +-inf are rejected (NaN compares false, so no isfinite pass).
    max_depth None: no upper bound, any finite reading (with the defaults, the same as
    ``np.isfinite(depth) & (depth > 0)``). inclusive=False: the open range
    (min_depth, max_depth) instead.
    """
    top = math.inf if max_depth is None else max_depth
    if not inclusive:
        return (depth > max(min_depth, 0.0)) & (depth < top)
    above = depth > 0 if min_depth <= 0 else (depth > 0) & (depth >= min_depth)
    return above & (depth < top if max_depth is None else depth <= top)


def pixel_points(
    u: np.ndarray, v: np.ndarray, z: np.ndarray, intrinsics: CameraIntrinsics
) -> np.ndarray:
    """(N, 3) float64 points for pixel columns u, rows v (N,) and depths z (N,) in metres.

    X = (u - cx) Z / fx, Y = (v - cy) Z / fy: the back-projection :func:`backproject`
    does, for pixels the caller has already picked.
    """
    points = np.empty((z.size, 3), dtype=np.float64)
    points[:, 2] = z
    points[:, 0] = (u - intrinsics.cx) * points[:, 2] / intrinsics.fx
    points[:, 1] = (v - intrinsics.cy) * points[:, 2] / intrinsics.fy
    return points


def _centroid(
    u: np.ndarray, v: np.ndarray, z: np.ndarray, intrinsics: CameraIntrinsics
) -> np.ndarray:
    """(3,) float64 mean of :func:`pixel_points`, as mean(X) = (mean(u Z) - cx mean(Z)) / fx.

    No (N, 3) array is built: three dot products over the N pixels.
    """
    z64 = z.astype(np.float64)
    n = z64.size
    z_mean = float(z64.sum()) / n
    x_mean = (float(np.dot(u, z64)) / n - intrinsics.cx * z_mean) / intrinsics.fx
    y_mean = (float(np.dot(v, z64)) / n - intrinsics.cy * z_mean) / intrinsics.fy
    return np.array([x_mean, y_mean, z_mean])


def backproject(depth: np.ndarray, intrinsics: CameraIntrinsics, mask: np.ndarray) -> np.ndarray:
    """(N, 3) float64 points (metres, camera optical frame) for the pixels where ``mask``.

    depth: (H, W) metres; mask: (H, W) bool, normally combined with
    :func:`valid_depth_mask` (invalid readings are not filtered here). Points are in
    row-major pixel order; X = (u - cx) Z / fx, Y = (v - cy) Z / fy, Z = depth[v, u].
    """
    if depth.shape != mask.shape:
        raise ValueError(f"mask: expected shape {depth.shape}, got {mask.shape}")
    flat_index = np.flatnonzero(mask)
    v, u = np.divmod(flat_index, depth.shape[1])
    return pixel_points(u, v, depth.reshape(-1)[flat_index], intrinsics)


def robust_depth_inliers(
    z: np.ndarray, k: float, min_relative_band: float = 0.0
) -> tuple[np.ndarray, float, float]:
    """Keep depths within median +- max(k * sigma, min_relative_band * median).

    z: (N,) valid depths in metres, N >= 1; k: robust sigmas kept, sigma = 1.4826 *
    MAD floored at MIN_DEPTH_SIGMA_M (so MAD = 0, a flat quantised face, still keeps
    the readings next to the median); min_relative_band: a floor on the half-width
    as a fraction of the median depth. Returns ((N,) bool keep, median, sigma), metres.
    Median and MAD ignore up to half of the points being outliers.
    """
    median = float(np.median(z))
    deviation = np.abs(z - np.asarray(median, dtype=z.dtype))
    sigma = max(MAD_TO_SIGMA * float(np.median(deviation)), MIN_DEPTH_SIGMA_M)
    return deviation <= max(k * sigma, min_relative_band * median), median, sigma


def _principal_frame(
    points: np.ndarray, centroid: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """R (3, 3), extents (3,) and residual of ``points`` about ``centroid``; see pca_frame."""
    centred = points - centroid
    covariance = centred.T @ centred / points.shape[0]
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)  # ascending
    major, minor = eigenvectors[:, 2].copy(), eigenvectors[:, 0].copy()
    # Minor axis toward the camera (the visible surface's outward normal).
    toward = float(minor @ centroid)
    if toward > 0 or (toward == 0 and minor[2] > 0):
        minor = -minor
    # Major axis: up in the image (negative y); ties broken by +x, then +z.
    for component, sign in ((1, -1.0), (0, 1.0), (2, 1.0)):
        if abs(major[component]) > 1e-9:
            if major[component] * sign < 0:
                major = -major
            break
    rotation = np.column_stack([major, np.cross(minor, major), minor])
    local = centred @ rotation
    low, high = np.percentile(local, _EXTENT_PERCENTILES, axis=0)
    extents = (high - low) * _EXTENT_SCALE
    residual = math.sqrt(max(float(eigenvalues[0]), 0.0))
    return rotation, extents, residual


def pca_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Principal-axes frame of (N, 3) points in metres, N >= 3.

    Returns ``(centroid (3,), R (3, 3), extents (3,), residual)``, all float64:

    - R is a proper rotation (det +1) whose columns are the principal axes in
      decreasing variance: major, middle, minor. Signs are deterministic: the
      minor axis points toward the camera (``minor . centroid <= 0``, i.e. the
      outward normal of a visible face); the major axis points up in the image
      (negative y; if it has no y component, +x, then +z); middle = minor x major.
    - extents: full size in metres along each axis, the 2nd-98th percentile spread
      of the coordinates scaled by 1/0.96 (exact for a uniformly sampled extent).
      For a visible surface the minor extent is its depth relief, not thickness.
    - residual: RMS of the minor-axis coordinate in metres (sqrt of the smallest
      covariance eigenvalue), i.e. how far the points are from their best-fit
      plane: sensor noise for a flat face, larger for curved or multi-face views.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 3:
        raise ValueError(f"points: expected an (N, 3) array with N >= 3, got {points.shape}")
    centroid = points.mean(axis=0)
    rotation, extents, residual = _principal_frame(points, centroid)
    return centroid, rotation, extents, residual


def rotation_to_quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(qx, qy, qz, qw)`` of a (3, 3) rotation matrix.

    Shepperd's method: the branch uses the largest of (trace, R00, R11, R22), so
    the square root is never of a small number. Canonical sign: qw >= 0; when
    qw == 0 (a half turn) the first non-zero of (qx, qy, qz) is positive.
    """
    m = np.asarray(rotation, dtype=np.float64)
    if m.shape != (3, 3):
        raise ValueError(f"rotation: expected a 3x3 matrix, got shape {m.shape}")
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    branch = int(np.argmax([trace, m[0, 0], m[1, 1], m[2, 2]]))
    if branch == 0:
        s = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif branch == 1:
        s = 2.0 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif branch == 2:
        s = 2.0 * math.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], 0.0))
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], 0.0))
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    quat = np.asarray(q, dtype=np.float64)
    quat /= np.linalg.norm(quat)
    if quat[3] < 0 or (quat[3] == 0 and quat[np.flatnonzero(quat[:3])[0]] < 0):
        quat = -quat
    qx, qy, qz, qw = (float(v) for v in quat)
    return qx, qy, qz, qw


def quaternion_to_rotation(quaternion: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """(3, 3) float64 rotation matrix of quaternion ``(qx, qy, qz, qw)`` (normalised first)."""
    q = np.asarray(quaternion, dtype=np.float64)
    norm = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
    if not norm > 1e-12:
        raise ValueError(f"quaternion: expected 4 values with a non-zero norm, got {q!r}")
    x, y, z, w = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _too_little_depth(
    fraction: float, valid: int, pixels: int, config: PoseConfig, evidence: dict[str, Any]
) -> SkillFailure:
    if fraction < config.min_valid_fraction:
        seen = f"only {fraction:.0%} of the object's pixels have depth"
        need = f"{valid} of {pixels}; need {config.min_valid_fraction:.0%}"
    else:
        seen, need = f"the object has only {valid} points with depth", f"need {config.min_points}"
    return SkillFailure(
        FailureCode.DEPTH_INVALID,
        f"{seen} ({need})",
        evidence,
        (
            Hint.move_camera("closer", f"move closer or change viewpoint: {seen}"),
            Hint.advice(
                f"check the object is {config.min_depth}-{config.max_depth} m from the camera"
            ),
        ),
    )


def estimate_pose(frame: Frame, mask: np.ndarray, config: PoseConfig) -> Pose6D | SkillFailure:
    """6D pose of the object under ``mask`` ((H, W) bool, non-zero = object) from depth.

    position: centroid (metres, ``frame.frame_id``) of the visible-surface points kept
    after the depth-validity and median/MAD outlier filters; it lies on the surface
    seen by the camera, not at the object's volumetric centre. orientation and
    extents: :func:`pca_frame` of those points (a deterministic stride subsample of
    at most ``config.max_points`` for the PCA; the centroid and median use them all).
    points_used counts the kept points. Returns a SkillFailure with NO_DEPTH,
    NO_CAMERA_INFO or DEPTH_INVALID (INVALID_INPUT for an empty mask; OUT_OF_RANGE when
    the depth readings exist but lie beyond ``config.max_depth``) instead.
    """
    if frame.depth is None:
        return SkillFailure(
            FailureCode.NO_DEPTH,
            "the frame has no depth image, so no 3D pose can be computed",
            {"frame_id": frame.frame_id},
            (Hint.fix_input("enable the depth stream (aligned to the colour image)", "depth"),),
        )
    if frame.intrinsics is None:
        return SkillFailure(
            FailureCode.NO_CAMERA_INFO,
            "the frame has no camera intrinsics, so depth cannot be turned into 3D points",
            {"frame_id": frame.frame_id},
            (Hint.fix_input("publish camera_info for the colour camera", "intrinsics"),),
        )
    depth = frame.depth
    mask = np.asarray(mask)
    if mask.shape != depth.shape:
        raise ValueError(f"mask: expected shape {depth.shape} (the depth's), got {mask.shape}")
    flat_index = np.flatnonzero(mask)
    mask_pixels = int(flat_index.size)
    if mask_pixels == 0:
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            "the object mask is empty",
            {"mask_pixels": 0},
            (Hint.fix_input("detect or segment the object again", "mask"),),
        )
    z = depth.reshape(-1)[flat_index]
    valid = valid_depth_mask(z, config.min_depth, config.max_depth)
    valid_points = int(np.count_nonzero(valid))
    fraction = valid_points / mask_pixels
    evidence: dict[str, Any] = {
        "mask_pixels": mask_pixels,
        "valid_points": valid_points,
        "valid_depth_fraction": round(fraction, 4),
        "min_valid_fraction": config.min_valid_fraction,
        "min_points": config.min_points,
        "depth_range_m": [config.min_depth, config.max_depth],
    }
    if fraction < config.min_valid_fraction or valid_points < config.min_points:
        readings = z[valid_depth_mask(z)]
        beyond = readings[readings > config.max_depth]
        if beyond.size >= max(config.min_points, readings.size // 2):
            # the sensor sees the object fine; it is just farther than we work
            distance = float(np.median(beyond))
            return SkillFailure(
                FailureCode.OUT_OF_RANGE,
                f"the object is about {distance:.2f} m away, beyond the {config.max_depth:.1f} m "
                f"working range",
                {**evidence, "depth_median_m": round(distance, 3)},
                (Hint.move_camera("closer", "move closer to the object"),),
            )
        return _too_little_depth(fraction, valid_points, mask_pixels, config, evidence)
    flat_index, z = flat_index[valid], z[valid]
    v, u = np.divmod(flat_index, depth.shape[1])
    intrinsics = frame.intrinsics
    # A curved surface's depths are skewed (a cylinder's silhouette lies far behind
    # its median), so the band is never narrower than half the object's width,
    # width = span_px * median / f, i.e. a fraction of the median depth.
    span_px = max(int(u.max() - u.min()), int(v[-1] - v[0])) + 1  # v is sorted
    band = _RELIEF_PER_WIDTH * span_px / min(intrinsics.fx, intrinsics.fy)
    keep, median, sigma = robust_depth_inliers(z, config.outlier_mad_k, band)
    kept = int(np.count_nonzero(keep))
    if kept < max(config.min_points, 3):
        return SkillFailure(
            FailureCode.DEPTH_INVALID,
            f"only {kept} of {valid_points} depth points are consistent with the median "
            f"depth {median:.3f} m (need {config.min_points})",
            {**evidence, "kept_points": kept, "depth_median_m": median},
            (
                Hint.move_camera(
                    "better_view", "change viewpoint: the depth under the mask is scattered"
                ),
            ),
        )
    if kept < valid_points:
        u, v, z = u[keep], v[keep], z[keep]
    centroid = _centroid(u, v, z, intrinsics)
    stride = -(-kept // max(config.max_points, 3))
    sample = pixel_points(u[::stride], v[::stride], z[::stride], intrinsics)
    rotation, extents, residual = _principal_frame(sample, centroid)
    return Pose6D(
        position=(float(centroid[0]), float(centroid[1]), float(centroid[2])),
        orientation=rotation_to_quaternion(rotation),
        frame_id=frame.frame_id,
        extents=(float(extents[0]), float(extents[1]), float(extents[2])),
        valid_depth_fraction=fraction,
        points_used=kept,
        residual=residual,
        quality={
            "depth_median_m": median,
            "depth_sigma_m": sigma,
            "outliers_rejected": float(valid_points - kept),
            "pca_points": float(sample.shape[0]),
        },
    )
