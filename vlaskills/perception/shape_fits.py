"""Primitive fits over many point clouds at once: cuboid, closed cylinder, sphere.

:mod:`.shapes` fits every primitive to every candidate of a frame. A candidate's
cloud is a few hundred points, so one fit costs what its few hundred numpy calls
cost (about 3 ms per cluster on a 2-core CPU, whatever the cluster's size). Here
the clouds are padded into one (C, N) batch (:class:`Clouds`) and every step runs
once for all of them, so a frame's fits cost little more than one did.

Each fit gives, per row, every point's residual (metres: its distance to the fitted
surface; padding holds garbage, masked by ``Clouds.valid``), the geometry (centre,
size, axes) and whether the fit applies (``ok``). The maths per primitive is in each
function's docstring; why each is fitted this way is in :mod:`.shapes`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .geometry import MAD_TO_SIGMA
from .solids import MIN_FIT_POINTS

__all__ = ["Clouds", "Fit", "cuboid_distances", "fit_boxes", "fit_cylinders", "fit_spheres"]

Vec3 = tuple[float, float, float]

_COARSE = np.radians(np.arange(0.0, 90.0, 7.5))  # footprint orientations tried first
_FINE = np.radians(np.arange(-6.0, 7.5, 1.5))  # then these around the best
_COARSE_COS, _COARSE_SIN = np.cos(_COARSE)[None, :, None], np.sin(_COARSE)[None, :, None]
_MIN_CIRCLE_POINTS = 10  # fewer points on a ring or silhouette band: no circle from them


@dataclass(frozen=True, eq=False)
class Clouds:
    """Point clouds padded to one batch.

    points: (C, N, 3) float64 metres, row c holding ``count[c]`` points then zeros.
    tol: (C, N) each point's tolerance (metres; padding 1). valid: (C, N) bool, the
    real points. count: (C,) int.
    """

    points: np.ndarray
    tol: np.ndarray
    valid: np.ndarray
    count: np.ndarray

    @classmethod
    def pad(cls, clouds: Sequence[np.ndarray], tols: Sequence[np.ndarray]) -> Clouds:
        count = np.array([len(c) for c in clouds], dtype=np.int64)
        size = int(count.max()) if len(count) else 0
        points = np.zeros((len(clouds), size, 3))
        tol = np.ones((len(clouds), size))
        for row, (cloud, t) in enumerate(zip(clouds, tols, strict=True)):
            points[row, : len(cloud)] = cloud
            tol[row, : len(cloud)] = t
        valid = np.arange(size)[None, :] < count[:, None]
        return cls(points, tol, valid, count)

    def __len__(self) -> int:
        return len(self.count)

    def take(self, rows: np.ndarray | Sequence[int]) -> Clouds:
        """These rows (repeats allowed), in this order."""
        rows = np.asarray(rows, dtype=np.intp)
        return Clouds(self.points[rows], self.tol[rows], self.valid[rows], self.count[rows])

    def keep(self, mask: np.ndarray) -> Clouds:
        """Each row's points where ``mask`` (C, N), compacted and padded again."""
        mask = mask & self.valid
        points = [p[m] for p, m in zip(self.points, mask, strict=True)]
        return Clouds.pad(points, [t[m] for t, m in zip(self.tol, mask, strict=True)])

    def mean(self) -> np.ndarray:
        """(C, 3) each row's mean point."""
        return mean_rows(self.points, self.valid, self.count)


@dataclass(frozen=True, eq=False)
class Fit:
    """One fit per row: residual (R, N) metres, centre (R, 3), size (R, 3) along the
    columns of axes (R, 3, 3), ok (R,) bool (False: no such solid fits that row)."""

    residual: np.ndarray
    centre: np.ndarray
    size: np.ndarray
    axes: np.ndarray
    ok: np.ndarray


def mean_rows(values: np.ndarray, mask: np.ndarray, count: np.ndarray) -> np.ndarray:
    """(R, K) the mean of each row's masked entries of (R, N, K) ``values``."""
    total = np.where(mask[..., None], values, 0.0).sum(axis=1)
    return np.asarray(total / np.maximum(count, 1)[:, None])


def _smallest(values: np.ndarray, valid: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """The rank-th smallest (0-based, per row) of each row's valid entries, for small
    ranks: one partition at max(rank), then a sort of the places before it (invalid
    entries sort last); a partition at every rank costs about twice as much."""
    filled = np.where(valid, values, np.inf)
    rank = np.broadcast_to(rank, filled.shape[:-1])
    last = int(rank.max())
    head = np.sort(np.partition(filled, last, axis=-1)[..., : last + 1], axis=-1)
    return np.take_along_axis(head, rank[..., None], -1)[..., 0]


def trimmed(values: np.ndarray, valid: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, ...]:
    """The ~1st and ~99th percentiles of each row's valid entries along the last axis of
    ``values`` ((..., N); ``count`` has the leading axes' shape or broadcasts to it):
    the (n // 100)-th smallest and largest. n // 100 is at most 3 for a subsampled
    cloud, so both are cheap selections from the two ends."""
    k = count // 100
    return _smallest(values, valid, k), -_smallest(-values, valid, k)


def median(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The (n // 2)-th smallest (0-based) of each row's n valid entries (the upper
    median): one sort of the rows (per-row ranks differ)."""
    filled = np.where(valid, values, np.inf)
    filled.sort(axis=-1)
    half = np.count_nonzero(valid, axis=-1) // 2
    return np.take_along_axis(filled, half[..., None], -1)[..., 0]


def _cross3(a: Vec3 | list[float], b: Vec3 | list[float]) -> Vec3:
    """a x b for two 3-vectors as Python floats (the same IEEE operations as numpy's)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm3(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def frame_vectors(axis: Sequence[float]) -> tuple[Vec3, Vec3, Vec3]:
    """(e1, e2, axis): a right-handed frame whose third vector is the unit ``axis``."""
    a = list(axis)
    e1 = _cross3(a, (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0))
    norm = _norm3(e1)
    e1 = (e1[0] / norm, e1[1] / norm, e1[2] / norm)
    return e1, _cross3(a, e1), (a[0], a[1], a[2])


def _frames(axes: np.ndarray) -> tuple[np.ndarray, list[tuple[Vec3, Vec3, Vec3]]]:
    """(R, 3, 3) frames with columns (e1, e2, axis) per row of (R, 3) ``axes``, and
    their vectors as floats."""
    vectors = [frame_vectors(a) for a in axes.tolist()]
    return np.array(vectors).transpose(0, 2, 1), vectors


def cuboid_distances(
    points: np.ndarray, centre: np.ndarray, axes: np.ndarray, size: np.ndarray
) -> np.ndarray:
    """(R, N) distance (metres) of each point of (R, N, 3) ``points`` to the surface of
    its row's cuboid (centre (R, 3), axes (R, 3, 3) columns, size (R, 3) edges)."""
    q = np.abs(np.matmul(points - centre[:, None, :], axes)) - size[:, None, :] / 2
    worst = q.max(axis=2)  # > 0 outside; inside, minus the distance to the nearest face
    outside = np.sqrt((np.maximum(q, 0) ** 2).sum(axis=2))
    return np.asarray(np.where(worst > 0, outside, -worst))


def _boxes_once(clouds: Clouds, axes: np.ndarray) -> Fit:
    """Per row, the cuboid standing on its ``axes`` row whose faces hold the most points.

    The footprint's orientation is searched (7.5, then 1.5 degree steps) for the most
    points on a face, then the least area, not for the least area alone: the
    minimum-area rectangle of an L (a front face and a side face seen from above)
    runs diagonally, with both faces inside it. The extents are the 1st and 99th
    percentiles, so a few stray readings do not inflate the box.
    """
    frame, _ = _frames(axes)
    local = np.matmul(clouds.points, frame)
    valid, count, tol = clouds.valid, clouds.count, clouds.tol
    z = local[..., 2]
    lo_z, hi_z = trimmed(z, valid, count)
    height = np.minimum(np.abs(z - lo_z[:, None]), np.abs(hi_z[:, None] - z))[:, None, :]
    x, y = local[:, None, :, 0], local[:, None, :, 1]
    on = valid[:, None, :]
    rows = np.arange(len(clouds))

    def search(c: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, ...]:
        # both footprint coordinates of every angle in one (R, 2A, N) array: one
        # partition and one pass of each elementwise step serve both edges
        a = c.shape[1]
        rotated = np.concatenate([c * x + s * y, -s * x + c * y], axis=1)
        lo, hi = trimmed(rotated, on, count[:, None])
        near = np.minimum(np.abs(rotated - lo[..., None]), np.abs(hi[..., None] - rotated))
        near = np.minimum(np.minimum(near[:, :a], near[:, a:]), height)  # nearest edge or cap
        shares = np.count_nonzero((near <= tol[:, None, :]) & on, axis=2) / count[:, None]
        extent = hi - lo
        area = extent[:, :a] * extent[:, a:]
        top = shares.max(axis=1, keepdims=True)
        best = np.argmin(np.where(shares == top, area, np.inf), axis=1)  # then the smallest
        return best, lo[rows, best], hi[rows, best], lo[rows, best + a], hi[rows, best + a]

    coarse, *_ = search(_COARSE_COS, _COARSE_SIN)
    fine = _COARSE[coarse][:, None] + _FINE[None, :]  # (R, 9) around the best coarse angle
    best, lo_a, hi_a, lo_b, hi_b = search(np.cos(fine)[..., None], np.sin(fine)[..., None])
    t = fine[rows, best][:, None]
    ua = np.cos(t) * frame[:, :, 0] + np.sin(t) * frame[:, :, 1]
    ub = -np.sin(t) * frame[:, :, 0] + np.cos(t) * frame[:, :, 1]
    box_axes = np.stack([ua, ub, axes], axis=2)
    mid = np.stack([(lo_a + hi_a) / 2, (lo_b + hi_b) / 2, (lo_z + hi_z) / 2], axis=1)
    centre = np.matmul(box_axes, mid[..., None])[..., 0]
    size = np.stack([hi_a - lo_a, hi_b - lo_b, hi_z - lo_z], axis=1)
    residual = cuboid_distances(clouds.points, centre, box_axes, size)
    return Fit(residual, centre, size, box_axes, np.ones(len(clouds), bool))


def fit_boxes(clouds: Clouds, axes: np.ndarray) -> Fit:
    """Per row, the cuboid standing on its (R, 3) ``axes`` row (see :func:`_boxes_once`),
    refitted once without the points more than 2 tolerances off it where that puts more
    points on it: a few mixed readings at a face's edge (5 % of a small carton, up to
    4 cm behind its front) stretch the trimmed extents, and the face they stretch no
    longer holds the front's points."""
    fit = _boxes_once(clouds, axes)
    gross = (fit.residual > 2 * clouds.tol) & clouds.valid
    n_gross = gross.sum(axis=1)
    redo = np.flatnonzero((n_gross > 0) & (clouds.count - n_gross >= MIN_FIT_POINTS))
    if len(redo) == 0:
        return fit
    refit = _boxes_once(clouds.take(redo).keep(~gross[redo]), axes[redo])
    again = cuboid_distances(clouds.points[redo], refit.centre, refit.axes, refit.size)
    tol, valid = clouds.tol[redo], clouds.valid[redo]
    better = np.count_nonzero((again <= tol) & valid, axis=1) > np.count_nonzero(
        (fit.residual[redo] <= tol) & valid, axis=1
    )
    rows = redo[better]
    fit.residual[rows] = again[better]
    fit.centre[rows], fit.size[rows], fit.axes[rows] = (
        refit.centre[better],
        refit.size[better],
        refit.axes[better],
    )
    return fit


def _circles(xy: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kasa algebraic circle fit of each row's masked (R, N, 2) points: centres (R, 2),
    radii (R,) (0 where the points are collinear or too few).

    The normal equations of [2x 2y 1] s = x^2 + y^2 on centred points reduce to a 2x2
    system in the centre's offset (the sums of x and y vanish), solved in closed form.
    """
    count = mask.sum(axis=1)
    mean = mean_rows(xy, mask, count)
    x = np.where(mask, xy[..., 0] - mean[:, :1], 0.0)
    y = np.where(mask, xy[..., 1] - mean[:, 1:], 0.0)
    rr = x * x + y * y
    sxx, sxy, syy = (x * x).sum(1), (x * y).sum(1), (y * y).sum(1)
    bx, by = (x * rr).sum(1), (y * rr).sum(1)
    det = sxx * syy - sxy * sxy
    solvable = det > 1e-30
    det = np.where(solvable, det, 1.0)
    ox = np.where(solvable, (bx * syy - by * sxy) / (2 * det), 0.0)
    oy = np.where(solvable, (by * sxx - bx * sxy) / (2 * det), 0.0)
    radius = np.sqrt(np.maximum(rr.sum(1) / np.maximum(count, 1) + ox * ox + oy * oy, 1e-12))
    return mean + np.stack([ox, oy], axis=1), np.where(solvable, radius, 0.0)


def fit_cylinders(
    clouds: Clouds, axes: np.ndarray, views: np.ndarray, size_tolerance: float
) -> list[Fit]:
    """Closed cylinders along each row's (R, 3) ``axes`` row: two fits per row.

    First a free circle (Kasa) across the axis, refitted once on the outer ring
    (radius >= 0.8 r) so a visible cap, whose points fill the disc, does not pull it
    in. Second, seen from the side, the circle whose diameter is the silhouette's width
    (the one thing the outline gives exactly), its depth from the visible arc: each
    point at offset u from the silhouette's middle says the axis is sqrt(r^2 - u^2)
    behind it (the median of those); it holds where a glossy or dark face leaves only
    two strips at the edges, which no free circle fits. A fit's diameter must match the
    visible width across the axis within ``size_tolerance`` (a plane is a cylinder of
    huge radius; that is not accepted). ``views``: (R, 3) unit directions to the
    points. Residuals are distances to the closed cylinder (side and caps).
    """
    valid, count = clouds.valid, clouds.count
    frame, vectors = _frames(axes)
    local = np.matmul(clouds.points, frame)
    xy = local[..., :2]
    # the silhouette across the axis, seen from the camera, is the diameter
    across_rows, side_on = [], []
    for (e1, _, a), view in zip(vectors, views.tolist(), strict=True):
        across3 = _cross3(a, view)
        norm = _norm3(across3)
        side_on.append(norm >= 0.3)  # else looking along the axis: every width is a diameter
        across_rows.append(tuple(v / norm for v in across3) if norm >= 0.3 else e1)
    across = np.array(across_rows)
    sideways = np.array(side_on)
    lo_w, hi_w = trimmed(np.einsum("rni,ri->rn", clouds.points, across), valid, count)
    width = hi_w - lo_w
    tolerance = size_tolerance * np.maximum(width, 1e-6)

    centre1, radius1 = _circles(xy, valid)
    ring = (np.linalg.norm(xy - centre1[:, None], axis=2) >= 0.8 * radius1[:, None]) & valid
    on_ring = ring.sum(axis=1) >= _MIN_CIRCLE_POINTS
    ring_centre, ring_radius = _circles(xy, ring)
    centre1 = np.where(on_ring[:, None], ring_centre, centre1)
    radius1 = np.where(on_ring, ring_radius, radius1)
    ok1 = np.abs(2 * radius1 - width) <= tolerance

    # across and away from the camera in the plane across the axis (local x, y)
    a2 = np.stack([np.einsum("ri,ri->r", across, frame[:, :, j]) for j in (0, 1)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        a2 = a2 / np.linalg.norm(a2, axis=1, keepdims=True)
    b2 = np.stack([-a2[:, 1], a2[:, 0]], axis=1)
    mean_xy = mean_rows(xy, valid, count)
    b2 = np.where(((b2 * mean_xy).sum(1) < 0)[:, None], -b2, b2)  # b2 away from the camera
    r, middle = width / 2, (lo_w + hi_w) / 2
    u = (xy * a2[:, None]).sum(2) - middle[:, None]  # across, from the silhouette's middle
    band = (np.abs(u) < 0.9 * r[:, None]) & valid
    n_band = band.sum(axis=1)
    behind = (xy * b2[:, None]).sum(2) + np.sqrt(np.maximum(r[:, None] ** 2 - u * u, 0.0))
    depth = median(behind, band)
    depth = np.where(n_band > 0, depth, 0.0)
    centre2 = a2 * middle[:, None] + b2 * depth[:, None]
    ok2 = sideways & (width > 0) & (n_band >= _MIN_CIRCLE_POINTS)

    z = local[..., 2]
    lo_z, hi_z = trimmed(z, valid, count)
    caps = np.maximum(lo_z[:, None] - z, z - hi_z[:, None])  # past the caps: > 0
    caps_out = np.maximum(caps, 0)
    mid_axis = axes * (lo_z + hi_z)[:, None] / 2
    fits = []
    for centre2d, radius, ok in ((centre1, radius1, ok1), (centre2, r, ok2)):
        side = np.linalg.norm(xy - centre2d[:, None], axis=2) - radius[:, None]
        worst = np.maximum(side, caps)
        residual = np.where(worst > 0, np.hypot(np.maximum(side, 0), caps_out), -worst)
        centre = frame[:, :, 0] * centre2d[:, :1] + frame[:, :, 1] * centre2d[:, 1:] + mid_axis
        size = np.stack([2 * radius, 2 * radius, hi_z - lo_z], axis=1)
        fits.append(Fit(residual, centre, size, frame, ok))
    return fits


def _solve3(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, x with a x = b ((R, 3, 3), (R, 3)), and whether a was invertible."""
    try:
        return np.linalg.solve(a, b[..., None])[..., 0], np.ones(len(a), bool)
    except np.linalg.LinAlgError:  # one singular row fails the whole stack: row by row
        x, ok = np.zeros_like(b), np.ones(len(a), bool)
        for i in range(len(a)):
            try:
                x[i] = np.linalg.solve(a[i], b[i])
            except np.linalg.LinAlgError:
                ok[i] = False
        return x, ok


def fit_spheres(clouds: Clouds, size_tolerance: float) -> Fit:
    """Per row, the algebraic sphere of :func:`vlaskills.perception.solids.fit_sphere`
    (two passes, the second on the points within 3 robust sigmas of the first), by its
    normal equations: on centred points they reduce to a 3x3 system. Not fitted where
    the outline is not roundish (even a third hidden, a sphere's is: its x and y extents
    within a factor 2), and not accepted unless its diameter matches the visible extent
    within ``size_tolerance``."""
    valid, count, points = clouds.valid, clouds.count, clouds.points
    lo, hi = trimmed(points.transpose(0, 2, 1)[:, :2], valid[:, None], count[:, None])
    extent = hi - lo
    ok = extent.max(axis=1) <= 2 * np.maximum(extent.min(axis=1), 1e-6)
    keep = valid
    centre, radius = np.zeros((len(clouds), 3)), np.zeros(len(clouds))
    absolute = np.zeros(valid.shape)
    for _ in range(2):
        n = keep.sum(axis=1)
        mean = mean_rows(points, keep, n)
        d = np.where(keep[..., None], points - mean[:, None], 0.0)
        rr = (d * d).sum(axis=2)
        offset, solvable = _solve3(np.einsum("rni,rnj->rij", d, d), np.einsum("rni,rn->ri", d, rr))
        offset *= 0.5
        ok &= solvable
        centre = mean + offset
        squared = rr.sum(axis=1) / np.maximum(n, 1) + (offset * offset).sum(axis=1)
        radius = np.sqrt(np.maximum(squared, 0.0))
        absolute = np.abs(np.linalg.norm(points - centre[:, None], axis=2) - radius[:, None])
        spread = MAD_TO_SIGMA * median(absolute, valid)[:, None]
        keep = (absolute <= 3 * (spread + 1e-6)) & valid
        ok &= keep.sum(axis=1) >= MIN_FIT_POINTS
    width = extent.max(axis=1)
    ok &= np.abs(2 * radius - width) <= size_tolerance * np.maximum(width, 1e-6)
    size = np.repeat(2 * radius[:, None], 3, axis=1)
    return Fit(absolute, centre, size, np.broadcast_to(np.eye(3), (len(clouds), 3, 3)), ok)
