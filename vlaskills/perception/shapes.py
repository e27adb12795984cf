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
(``tie_cost``); the share is the score. Fits are linear, and :func:`classify_shapes`
runs them for every candidate of a frame in one batch (:mod:`.shape_fits`):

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

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .shape_fits import (
    Clouds,
    Fit,
    cuboid_distances,
    fit_boxes,
    fit_cylinders,
    fit_spheres,
    frame_vectors,
)
from .support import check_ranges, plane_through

__all__ = [
    "SHAPES",
    "ShapeEstimate",
    "ShapeParams",
    "classify_shape",
    "classify_shapes",
    "cuboid_residuals",
    "face_in_plane",
    "in_plane",
    "rectangularity",
]

SHAPES = ("object", "box", "cylinder", "sphere")
_MAX_POINTS = 300  # a deterministic subsample: enough for a share, fast to fit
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

    def tolerance(self, points: np.ndarray, noise_at_1m: float) -> np.ndarray:
        """(N,) tol(z) of the module docstring for (N, 3) points, metres."""
        return np.asarray(self.band_m + 3 * noise_at_1m * points[:, 2] ** 2)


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


def cuboid_residuals(
    points: np.ndarray, centre: np.ndarray, axes: np.ndarray, size: np.ndarray
) -> np.ndarray:
    """(N,) distance (metres) of each point to the surface of a cuboid."""
    return cuboid_distances(points[None], centre[None], axes[None], size[None])[0]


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
    e1, e2, _ = frame_vectors(normal.tolist())
    return np.asarray((points - points.mean(axis=0)) @ np.array([e1, e2]).T)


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


_Candidate = tuple[float, float, Fit, int]  # cost, share, the fits, the row in them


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
    return classify_shapes([points], params, up=up, noise_at_1m=noise_at_1m)[0]


def classify_shapes(
    clouds: Sequence[np.ndarray],
    params: ShapeParams = ShapeParams(),
    *,
    up: np.ndarray | None = None,
    noise_at_1m: float = 0.0,
) -> list[ShapeEstimate]:
    """:func:`classify_shape` of each of ``clouds``, every primitive fitted to all of
    them in one batch (:mod:`.shape_fits`): a frame's candidates cost about one fit."""
    clouds = [np.asarray(c, dtype=np.float64) for c in clouds]
    candidates: list[dict[str, _Candidate]] = [{} for _ in clouds]
    fitted = [i for i, c in enumerate(clouds) if len(c) >= params.min_points]
    if fitted:
        found = _fit([clouds[i] for i in fitted], params, up, noise_at_1m)
        for i, f in zip(fitted, found, strict=True):
            candidates[i] = f
    return [_choose(c, f, params) for c, f in zip(clouds, candidates, strict=True)]


def _fit(
    clouds: list[np.ndarray], params: ShapeParams, up: np.ndarray | None, noise_at_1m: float
) -> list[dict[str, _Candidate]]:
    """Every primitive's best fit (the lowest cost) per cloud, by name."""
    # a deterministic subsample of at most _MAX_POINTS per cloud: enough for a share
    sample = [c[:: -(-len(c) // _MAX_POINTS)] for c in clouds]
    batch = Clouds.pad(sample, [params.tolerance(s, noise_at_1m) for s in sample])
    rows = np.arange(len(batch))
    mean = batch.mean()
    views = mean / np.linalg.norm(mean, axis=1, keepdims=True)  # towards the points
    centred = np.where(batch.valid[..., None], batch.points - mean[:, None], 0.0)
    # (C, 3, 3) principal axes as columns, the largest spread first
    principal = np.linalg.eigh(np.einsum("rni,rnj->rij", centred, centred))[1][:, :, ::-1]
    best: list[dict[str, _Candidate]] = [{} for _ in clouds]

    def consider(name: str, fits: list[Fit], owners: np.ndarray) -> None:
        # each fit's truncated quadratic cost (MSAC, its mean) and share of points within
        # tolerance; per cloud the lowest cost is kept, the first of equals
        n, valid = batch.count[owners], batch.valid[owners]
        scored = []
        for fit in fits:
            ratio = fit.residual / batch.tol[owners]
            squared = np.where(valid, np.minimum(ratio * ratio, 1.0), 0.0)
            share = np.count_nonzero((ratio <= 1.0) & valid, axis=1) / n
            scored.append((fit, squared.sum(axis=1) / n, share))
        for r, owner in enumerate(owners.tolist()):
            for fit, cost, share in scored:
                if fit.ok[r] and (name not in best[owner] or cost[r] < best[owner][name][0]):
                    best[owner][name] = (float(cost[r]), float(share[r]), fit, r)

    # with a known up, a box rests on a face: its axis is up (a box leaning at an angle
    # is not told from a tapered bin); without, any principal axis may be its edge
    if up is not None:
        box_owners = rows
        box_axes = np.tile(np.asarray(up, np.float64), (len(batch), 1))
    else:
        box_owners = np.repeat(rows, 3)
        box_axes = principal.transpose(0, 2, 1).reshape(-1, 3)
    consider("box", [fit_boxes(batch.take(box_owners), box_axes)], box_owners)
    owners: list[int] = []
    axes: list[np.ndarray] = []
    for c in rows.tolist():
        cylinder_axes = [principal[c, :, j] for j in range(3)]
        if up is not None:  # standing on up, or lying along the box's longer footprint edge
            _, _, fit, r = best[c]["box"]
            long_edge = fit.axes[r][:, int(np.argmax(fit.size[r][:2]))]
            cylinder_axes = [np.asarray(up, np.float64), long_edge, principal[c, :, 0]]
        tried: list[np.ndarray] = []
        for axis in cylinder_axes:
            if any(abs(float(axis @ t)) > _SAME_AXIS for t in tried):
                continue  # the same axis again (a principal axis along up): the same fits
            tried.append(axis)
            owners.append(c)
            axes.append(axis)
    cylinder_owners = np.array(owners, dtype=np.intp)
    consider(
        "cylinder",
        fit_cylinders(
            batch.take(cylinder_owners),
            np.array(axes),
            views[cylinder_owners],
            params.size_tolerance,
        ),
        cylinder_owners,
    )
    consider("sphere", [fit_spheres(batch, params.size_tolerance)], rows)
    return best


def _choose(points: np.ndarray, fits: dict[str, _Candidate], params: ShapeParams) -> ShapeEstimate:
    """The named solid among the fits, or an object.

    The most points on the surface first; among fits that nearly tie on that (noisy
    depth puts every point within every fit's tolerance), the lowest cost; within
    ``tie_cost`` of it, the more specific solid.
    """
    shares = {name: round(fit[1], 4) for name, fit in fits.items()}
    accepted = {n: f for n, f in fits.items() if f[1] >= params.min_share}
    if not accepted:
        centre = points.sum(axis=0) / len(points) if len(points) else np.zeros(3)
        spread = np.ptp(points, axis=0) if len(points) else np.zeros(3)
        return ShapeEstimate("object", params.object_score, centre, spread, np.eye(3), shares)
    top = max(f[1] for f in accepted.values())
    accepted = {n: f for n, f in accepted.items() if f[1] >= top - params.share_margin}
    least = min(f[0] for f in accepted.values())
    name = next(n for n in _SPECIFIC if n in accepted and accepted[n][0] <= least + params.tie_cost)
    _, share, fit, r = accepted[name]
    return ShapeEstimate(
        name, share, fit.centre[r].copy(), fit.size[r].copy(), np.array(fit.axes[r]), shares
    )
