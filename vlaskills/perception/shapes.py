"""Which solid a cluster of depth points is: box, cylinder, sphere, or just an object.

Each primitive is fitted to the cluster's visible surface (points in metres, camera
optical frame) and scored by its *share*: the fraction of the points within

    tol(z) = band_m + 3 * noise_at_1m * z**2

metres of the fitted surface (``band_m``: how far a real surface departs from the
ideal solid — a cardboard box bulges, a cup has a rim; the z**2 term: three sigmas
of the depth noise). Among the primitives whose share reaches ``min_share``, those
within ``share_margin`` of the best share are compared by a truncated quadratic cost
of residual / tol (noisy depth puts every point within every fit's tolerance; the
cost still tells a cup from a ball), the more specific solid winning a tie
(``tie_cost``); the share is the score. Fits are linear and take microseconds, so
every candidate of a frame can be tried:

- box: the footprint is the minimum-area rectangle (OpenCV ``minAreaRect``) of the
  points projected along a candidate "up" axis, the height their range along it;
  each point's residual is its distance to the nearest face of that cuboid (the
  footprint's orientation is searched for the most points on faces). The axis is
  the scene's up when known (the normal of a horizontal support: a box rests on a
  face, so a tapered bin or a tilted panel fits poorly), else each principal axis.
- cylinder: a circle (Kasa's algebraic fit, refitted on the outer ring so a visible
  cap does not shrink it) through the points projected along a candidate axis: up
  (standing cups, cans, bottles), the longest horizontal extent (a bottle lying
  down), the principal axes; residuals are distances to the closed cylinder (side
  and caps). Its diameter must match the visible width across the axis within
  ``size_tolerance`` (a plane is a cylinder of huge radius; that is not accepted).
- sphere: :func:`vlaskills.perception.solids.fit_sphere`, with its diameter matching
  the visible extent within ``size_tolerance``.

A cluster no primitive explains is an "object": present, shape unknown, scored
``object_score``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .solids import MIN_FIT_POINTS
from .support import check_ranges, plane_through

__all__ = [
    "SHAPES",
    "ShapeEstimate",
    "ShapeParams",
    "classify_shape",
    "cuboid_residuals",
    "face_in_plane",
    "in_plane",
    "rectangularity",
]

SHAPES = ("object", "box", "cylinder", "sphere")
_MAX_POINTS = 300  # a deterministic subsample: enough for a share, fast to fit
_NONE = np.zeros(0)
_SPECIFIC = ("sphere", "cylinder", "box")  # on a tie, the more specific solid is named
_SAME_AXIS = 0.966  # cosine above which two candidate axes give nearly one cylinder (15 deg)


@dataclass(frozen=True)
class ShapeParams:
    """How shapes are fitted and accepted (metres unless said otherwise)."""

    band_m: float = 0.005  # a real surface departs this far from its ideal solid
    min_share: float = 0.8  # a primitive must explain this share of the points
    size_tolerance: float = 0.35  # fitted diameter vs visible width: within this fraction
    object_score: float = 0.5  # score of a solid no primitive explains
    min_points: int = 30  # fewer points: "object" without trying
    tie_cost: float = 0.003  # fits whose costs differ by less are a tie (the specific wins)
    share_margin: float = 0.03  # fits whose shares differ by less are compared by cost

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "band_m": (0.0, 0.1),
                "min_share": (0.0, 1.0),
                "size_tolerance": (0.0, 10.0),
                "object_score": (0.0, 1.0),
                "min_points": (4, 1_000_000),
                "tie_cost": (0.0, 1.0),
                "share_margin": (0.0, 1.0),
            },
        )


@dataclass(frozen=True, eq=False)
class ShapeEstimate:
    """The chosen shape of one cluster.

    centre: (3,) metres. size: (3,) metres along ``axes``' columns (box: edges;
    cylinder: diameter, diameter, length along the axis, the axis being column 3;
    sphere: the diameter thrice; object: the points' spread). shares: each tried
    primitive's best share (0..1), for evidence.
    """

    shape: str
    score: float
    centre: np.ndarray
    size: np.ndarray
    axes: np.ndarray
    shares: dict[str, float] = field(default_factory=dict)


def _trimmed(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ~1st and ~99th percentiles along the last axis (a partition: a tenth of the
    cost of np.quantile on a few hundred points)."""
    n = x.shape[-1]
    k = n // 100
    part = np.array(x, copy=True)  # what np.partition does, without its wrapper
    part.partition((k, n - 1 - k))
    return part[..., k], part[..., n - 1 - k]


Vec3 = tuple[float, float, float]


def _cross3(a: Vec3 | list[float], b: Vec3 | list[float]) -> Vec3:
    """a x b for two 3-vectors as Python floats (the same IEEE operations as on numpy
    scalars, at a fraction of their overhead; np.cross costs ~20 times more)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for two 3-vectors."""
    return np.array(_cross3(a.tolist(), b.tolist()))


def _norm3(v: Vec3) -> float:
    """|v|, summed in np.linalg.norm's order (so the same float)."""
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _frame_vectors(axis: np.ndarray) -> tuple[Vec3, Vec3, Vec3]:
    """(e1, e2, axis) of :func:`_basis`, as Python floats."""
    a = axis.tolist()
    e1 = _cross3(a, (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0))
    norm = _norm3(e1)
    e1 = (e1[0] / norm, e1[1] / norm, e1[2] / norm)
    return e1, _cross3(a, e1), (a[0], a[1], a[2])


def _columns(e1: Vec3, e2: Vec3, e3: Vec3) -> np.ndarray:
    """(3, 3) array with these columns."""
    return np.array([[e1[0], e2[0], e3[0]], [e1[1], e2[1], e3[1]], [e1[2], e2[2], e3[2]]])


def _basis(axis: np.ndarray) -> np.ndarray:
    """(3, 3) columns (e1, e2, axis), right-handed, for a unit ``axis``."""
    return _columns(*_frame_vectors(axis))


def _mean_rows(v: np.ndarray) -> np.ndarray:
    """v.mean(axis=0) (the same sum and division), without its Python wrapper."""
    return np.asarray(v.sum(axis=0) / len(v))


def _row_norms(v: np.ndarray) -> np.ndarray:
    """(N,) |row| of (N, K) ``v``: np.linalg.norm(v, axis=1) (the same sums), without
    its wrapper."""
    squared = v * v
    return np.sqrt(squared.sum(axis=1))


def cuboid_residuals(
    points: np.ndarray, centre: np.ndarray, axes: np.ndarray, size: np.ndarray
) -> np.ndarray:
    """(N,) distance (metres) of each point to the surface of a cuboid."""
    q = np.abs((points - centre) @ axes) - size / 2
    worst = q.max(axis=1)  # > 0 outside; inside, minus the distance to the nearest face
    outside = _row_norms(np.maximum(q, 0))
    return np.asarray(np.where(worst > 0, outside, -worst))


_COARSE = np.radians(np.arange(0.0, 90.0, 7.5))  # footprint orientations tried first
_FINE = np.radians(np.arange(-6.0, 7.5, 1.5))  # then these around the best
_COARSE_COS, _COARSE_SIN = np.cos(_COARSE)[:, None], np.sin(_COARSE)[:, None]


def _box(points: np.ndarray, axis: np.ndarray, tol: np.ndarray) -> tuple[np.ndarray, tuple]:
    """The cuboid standing on ``axis`` whose faces hold the most points, refitted once
    without the points far off it: a few mixed readings at a face's edge (5 % of a small
    carton, up to 4 cm behind its front) stretch the trimmed extents, and the face they
    stretch no longer holds the front's points."""
    residual, geometry = _box_once(points, axis, tol)
    gross = residual > 2 * tol
    if not gross.any() or len(points) - int(gross.sum()) < MIN_FIT_POINTS:
        return residual, geometry
    _, refit = _box_once(points[~gross], axis, tol[~gross])
    centre, size, axes = refit
    again = cuboid_residuals(points, centre, axes, size)
    if np.count_nonzero(again <= tol) > np.count_nonzero(residual <= tol):
        return again, refit
    return residual, geometry


def _box_once(points: np.ndarray, axis: np.ndarray, tol: np.ndarray) -> tuple[np.ndarray, tuple]:
    """The cuboid standing on ``axis`` whose faces hold the most points.

    The footprint's orientation is searched (7.5, then 1.5 degree steps) for the most points on
    a face, not for the least area: the minimum-area rectangle of an L (a front face
    and a side face seen from above) runs diagonally, with both faces inside it.
    The extents are the 1st and 99th percentiles, so a few stray readings do not
    inflate the box.
    """
    frame = _basis(axis)
    local = points @ frame
    lo_z, hi_z = _trimmed(local[:, 2])
    height = np.minimum(np.abs(local[:, 2] - lo_z), np.abs(hi_z - local[:, 2]))
    x, y = local[:, 0], local[:, 1]
    n = len(points)
    k = n // 100  # the trimmed extents of _trimmed

    def search(c: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, ...]:
        # both footprint coordinates of every angle in one (2A, N) array: one partition
        # and one pass of each elementwise step serve both edges
        count = len(c)
        rotated = np.empty((2 * count, n))
        np.multiply(c, x, out=rotated[:count])
        rotated[:count] += s * y  # along the first edge: c x + s y
        np.multiply(-s, x, out=rotated[count:])
        rotated[count:] += c * y  # along the second: -s x + c y
        part = np.partition(rotated, (k, n - 1 - k), axis=1)
        lo, hi = part[:, k], part[:, n - 1 - k]
        near = np.abs(rotated - lo[:, None])
        np.minimum(near, np.abs(np.subtract(hi[:, None], rotated, out=rotated)), out=near)
        near = np.minimum(near[:count], near[count:], out=near[:count])  # the nearest edge
        np.minimum(near, height, out=near)  # ... or cap
        shares = np.count_nonzero(near <= tol, axis=1) / n
        extent = hi - lo
        return (
            shares,
            extent[:count] * extent[count:],
            lo[:count],
            hi[:count],
            lo[count:],
            hi[count:],
        )

    # coarse (7.5 degrees) then fine (1.5 degrees) around the best coarse angle
    shares, area, *_ = search(_COARSE_COS, _COARSE_SIN)
    start = _COARSE[int(np.lexsort((area, -shares))[0])]
    fine = start + _FINE
    shares, area, lo_a, hi_a, lo_b, hi_b = search(np.cos(fine)[:, None], np.sin(fine)[:, None])
    best = int(np.lexsort((area, -shares))[0])  # most points on faces, then the smallest
    t = fine[best]
    ua = np.cos(t) * frame[:, 0] + np.sin(t) * frame[:, 1]
    ub = -np.sin(t) * frame[:, 0] + np.cos(t) * frame[:, 1]
    axes = np.column_stack([ua, ub, axis])
    mid = np.array(
        [(lo_a[best] + hi_a[best]) / 2, (lo_b[best] + hi_b[best]) / 2, (lo_z + hi_z) / 2]
    )
    centre = axes @ mid
    size = np.array([hi_a[best] - lo_a[best], hi_b[best] - lo_b[best], hi_z - lo_z])
    return cuboid_residuals(points, centre, axes, size), (centre, size, axes)


def rectangularity(xy: np.ndarray) -> float:
    """How much of its minimum-area rectangle a planar patch's outline fills (0..1).

    ``xy``: (N, 2) metres, the patch's points in its own plane. The ratio is the area of
    their convex hull over that of their minimum-area rectangle (OpenCV). A box's face
    is a rectangle (Middlebury's cartons 0.90-0.97; occluders and holes cut corners of
    generated boxes' faces under realistic depth); an ellipse fills pi/4 = 0.79, and
    the flat spots of a motorcycle's fairing and a bottle's label, 0.76-0.83.
    """
    import cv2

    if len(xy) < 3:
        return 0.0
    xy = np.ascontiguousarray(xy, dtype=np.float32)
    hull = cv2.convexHull(xy)
    (_, (width, height), _) = cv2.minAreaRect(xy)
    return float(cv2.contourArea(hull)) / max(float(width * height), 1e-12)


def in_plane(points: np.ndarray, tol: np.ndarray | float) -> np.ndarray:
    """(M, 2) coordinates in their least-squares plane of the (N, 3) points within
    ``tol`` (metres, per point or one) of it: a few mixed readings off a face would
    stretch its outline."""
    normal, offset = plane_through(points)
    near = np.abs(points @ normal + offset) <= tol
    if np.count_nonzero(near) >= 10:
        points = points[near]
        normal = plane_through(points)[0]
    basis = _basis(normal)
    return np.asarray((points - points.mean(axis=0)) @ basis[:, :2])


def face_in_plane(estimate: ShapeEstimate, points: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """(M, 2) coordinates, along the box's other two edges, of the points within ``tol``
    of the fitted box's face that holds the most of them (and inside its edges): one
    face, without the neighbouring faces' points that lie near its rim."""
    q = (points - estimate.centre) @ estimate.axes
    half = estimate.size / 2
    best = np.zeros(0, dtype=np.intp)
    best_axis = 0
    for axis in range(3):
        for side in (-1.0, 1.0):
            on = np.abs(q[:, axis] - side * half[axis]) <= tol
            if np.count_nonzero(on) > len(best):
                best, best_axis = np.flatnonzero(on), axis
    others = np.array([a for a in range(3) if a != best_axis])
    return np.asarray(q[best][:, others])


def _circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Kasa algebraic circle fit of (N, 2) points: centre (2,), radius.

    The normal equations of [2x 2y 1] s = x^2 + y^2 on centred points reduce to a 2x2
    system in the centre's offset (the sums of x and y vanish), solved in closed form:
    a handful of dot products instead of a general solver.
    """
    mean = _mean_rows(xy)
    x = xy[:, 0] - mean[0]
    y = xy[:, 1] - mean[1]
    rr = x * x + y * y
    sxx, sxy, syy = float(x @ x), float(x @ y), float(y @ y)
    bx, by = float(x @ rr), float(y @ rr)
    det = sxx * syy - sxy * sxy
    if det <= 1e-30:
        return mean, 0.0
    ox = (bx * syy - by * sxy) / (2 * det)
    oy = (by * sxx - bx * sxy) / (2 * det)
    radius = math.sqrt(max(float(rr.sum()) / len(rr) + ox * ox + oy * oy, 1e-12))
    return mean + np.array([ox, oy]), radius


def _side_residuals(
    xy: np.ndarray, caps: np.ndarray, caps_out: np.ndarray, centre2: np.ndarray, radius: float
) -> np.ndarray:
    """Residuals of local points (axis along z; ``xy`` across it) to a closed cylinder,
    given their signed distances past its caps (``caps``; ``caps_out``: those > 0, else 0)."""
    side = _row_norms(xy - centre2) - radius
    worst = np.maximum(side, caps)
    outside = np.hypot(np.maximum(side, 0), caps_out)
    return np.asarray(np.where(worst > 0, outside, -worst))


def _cylinders(
    points: np.ndarray, axis: np.ndarray, size_tol: float, view: Vec3 | None = None
) -> list[tuple]:
    """Closed cylinders along ``axis`` through the points: (residuals, geometry) each.

    Two fits: a free circle (Kasa), refitted once on the outer ring (radius >= 0.8 r) so
    a visible cap, whose points fill the disc, does not pull it in; and, seen from the
    side, the circle whose diameter is the silhouette's width (the one thing the
    outline gives exactly), its depth from the visible arc: each point at offset u
    from the silhouette's middle says the axis is sqrt(r^2 - u^2) behind it (the
    median of those). The second holds where a glossy or dark face leaves only two
    strips at the edges, which no free circle fits.

    ``view``: the unit direction to the points' mean, when the caller has it.
    """
    e1, e2, a = _frame_vectors(axis)
    frame = _columns(e1, e2, a)
    local = points @ frame
    xy = local[:, :2]
    # the silhouette across the axis, seen from the camera, is the diameter
    if view is None:
        mean = points.mean(axis=0)
        view = tuple((mean / np.linalg.norm(mean)).tolist())
    across3 = _cross3(a, view)
    norm = _norm3(across3)
    side_on = norm >= 0.3  # else looking along the axis: every width is a diameter
    if side_on:
        across3 = (across3[0] / norm, across3[1] / norm, across3[2] / norm)
    across = np.array(across3) if side_on else frame[:, 0]
    lo_w, hi_w = _trimmed(points @ across)
    width = float(hi_w - lo_w)
    circles = []
    centre2, radius = _circle(xy)
    ring = _row_norms(xy - centre2) >= 0.8 * radius
    if np.count_nonzero(ring) >= 10:
        centre2, radius = _circle(xy[ring])
    if abs(2 * radius - width) <= size_tol * max(width, 1e-6):
        circles.append((centre2, radius))
    if side_on and width > 0:
        a2x = across3[0] * e1[0] + across3[1] * e1[1] + across3[2] * e1[2]
        a2y = across3[0] * e2[0] + across3[1] * e2[1] + across3[2] * e2[2]
        norm2 = math.sqrt(a2x * a2x + a2y * a2y)
        a2x, a2y = a2x / norm2, a2y / norm2
        b2x, b2y = -a2y, a2x
        mx, my = _mean_rows(xy).tolist()
        if b2x * mx + b2y * my < 0:  # b2 points away from the camera (local origin)
            b2x, b2y = -b2x, -b2y
        r, middle = width / 2, float(lo_w + hi_w) / 2
        u = xy @ np.array([a2x, a2y]) - middle  # across the axis, from the silhouette's middle
        keep = np.abs(u) < 0.9 * r
        if np.count_nonzero(keep) >= 10:
            behind = xy[keep] @ np.array([b2x, b2y]) + np.sqrt(r * r - u[keep] ** 2)
            half = len(behind) // 2
            behind.partition(half)
            depth = float(behind[half])  # the median
            circles.append((np.array([a2x * middle + b2x * depth, a2y * middle + b2y * depth]), r))
    out = []
    if circles:
        z = local[:, 2]
        lo_z, hi_z = _trimmed(z)
        low, high = float(lo_z), float(hi_z)
        caps = np.maximum(lo_z - z, z - hi_z)  # past the caps: > 0
        caps_out = np.maximum(caps, 0)
        for centre2, radius in circles:
            residual = _side_residuals(xy, caps, caps_out, centre2, radius)
            centre = frame[:, 0] * centre2[0] + frame[:, 1] * centre2[1] + axis * (low + high) / 2
            geometry = (centre, np.array([2 * radius, 2 * radius, high - low]), frame)
            out.append((residual, geometry))
    return out


def _algebraic_sphere(points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray] | None:
    """The algebraic sphere fit of :func:`vlaskills.perception.solids.fit_sphere` (two
    passes, the second on the points within 3 robust sigmas of the first), by its
    normal equations: on centred points they reduce to a 3x3 system (a general
    least-squares solver costs several times more on a few hundred points). With the
    centre and radius: every point's distance to the sphere."""
    keep = None  # the first pass takes every point
    centre, radius = np.zeros(3), 0.0
    absolute = _NONE
    for _ in range(2):
        p = points if keep is None else points[keep]
        mean = _mean_rows(p)
        d = p - mean
        rr = np.einsum("ij,ij->i", d, d)
        try:
            offset = 0.5 * np.linalg.solve(d.T @ d, d.T @ rr)
        except np.linalg.LinAlgError:
            return None
        centre = mean + offset
        radius = math.sqrt(max(float(rr.sum()) / len(rr) + float(offset @ offset), 0.0))
        absolute = np.abs(_row_norms(points - centre) - radius)
        half = len(absolute) // 2
        median = float(np.partition(absolute, half)[half])
        keep = absolute <= 3 * (1.4826 * median + 1e-6)
        if np.count_nonzero(keep) < MIN_FIT_POINTS:
            return None
    return centre, radius, absolute


def _sphere(points: np.ndarray, size_tol: float) -> tuple[np.ndarray, tuple]:
    lo, hi = _trimmed(points[:, :2].T)
    extent = hi - lo
    if extent.max() > 2 * max(float(extent.min()), 1e-6):
        return _NONE, ()  # even a third hidden, a sphere's outline is roundish: no fit needed
    fit = _algebraic_sphere(points)
    if fit is None:
        return _NONE, ()
    centre, radius, residual = fit
    width = float(extent.max())
    if not abs(2 * radius - width) <= size_tol * max(width, 1e-6):
        return _NONE, ()
    return residual, (centre, np.full(3, 2 * radius), np.eye(3))


def classify_shape(
    points: np.ndarray,
    params: ShapeParams = ShapeParams(),
    *,
    up: np.ndarray | None = None,
    noise_at_1m: float = 0.0,
) -> ShapeEstimate:
    """The shape of the solid whose visible surface is ``points`` ((N, 3) metres).

    up: the scene's up (camera frame, unit), e.g. a horizontal support's normal
    oriented away from gravity; None when unknown. noise_at_1m: the depth sigma at
    1 m (metres), e.g. measured on the supports.
    """
    points = np.asarray(points, dtype=np.float64)
    centre0 = _mean_rows(points) if len(points) else np.zeros(3)
    spread = np.ptp(points, axis=0) if len(points) else np.zeros(3)
    if len(points) < params.min_points:
        return ShapeEstimate("object", params.object_score, centre0, spread, np.eye(3))
    stride = -(-len(points) // _MAX_POINTS)
    pts = points[::stride]
    n = len(pts)
    tol = params.band_m + 3 * noise_at_1m * pts[:, 2] ** 2
    mean = _mean_rows(pts)
    view = tuple((mean / np.linalg.norm(mean)).tolist())  # towards the points, for cylinders
    centred = pts - mean
    _, vectors = np.linalg.eigh(centred.T @ centred)
    principal = [vectors[:, i] for i in (2, 1, 0)]  # largest spread first
    # with a known up, a box rests on a face: its axis is up (a box leaning at an angle
    # is not told from a tapered bin); without, any principal axis may be its edge
    axes = [np.asarray(up, np.float64)] if up is not None else principal
    fits: dict[str, tuple[float, float, tuple]] = {}  # name: (cost, share, geometry)

    def consider(name: str, residual: np.ndarray, geometry: tuple) -> None:
        if not geometry:
            return
        ratio = residual / tol
        squared = ratio * ratio
        np.minimum(squared, 1.0, out=squared)
        cost = float(squared.sum()) / n  # truncated quadratic (MSAC), its mean
        if name not in fits or cost < fits[name][0]:
            fits[name] = (cost, np.count_nonzero(ratio <= 1.0) / n, geometry)

    for axis in axes:
        consider("box", *_box(pts, axis, tol))
    cylinder_axes = principal
    if up is not None and "box" in fits:  # standing on up, or lying along the footprint
        _, size, box_axes = fits["box"][2]
        cylinder_axes = [axes[0], box_axes[:, int(np.argmax(size[:2]))], principal[0]]
    tried: list[np.ndarray] = []
    for axis in cylinder_axes:
        if any(abs(float(axis @ t)) > _SAME_AXIS for t in tried):
            continue  # the same axis again (a principal axis along up): the same fits
        tried.append(axis)
        for residual, geometry in _cylinders(pts, axis, params.size_tolerance, view):
            consider("cylinder", residual, geometry)
    consider("sphere", *_sphere(pts, params.size_tolerance))
    shares = {name: round(fit[1], 4) for name, fit in fits.items()}
    accepted = {n: f for n, f in fits.items() if f[1] >= params.min_share}
    if not accepted:
        return ShapeEstimate("object", params.object_score, centre0, spread, np.eye(3), shares)
    # the most points on the surface first; among fits that nearly tie on that (noisy
    # depth puts every point within every fit's tolerance), the lowest cost; within
    # ``tie_cost`` of it, the more specific solid
    top = max(f[1] for f in accepted.values())
    accepted = {n: f for n, f in accepted.items() if f[1] >= top - params.share_margin}
    best = min(f[0] for f in accepted.values())
    name = next(n for n in _SPECIFIC if n in accepted and accepted[n][0] <= best + params.tie_cost)
    _, share, (centre, size, frame) = accepted[name]
    return ShapeEstimate(name, share, centre, size, frame, shares)
