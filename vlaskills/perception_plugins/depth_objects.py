"""``depth_objects`` detector: class-agnostic objects from registered depth, no model.

Classic tabletop perception for the things an RGB vocabulary has no word for (a
cardboard box, a can, "the thing on the table"): the scene's support surfaces are
found (:mod:`vlaskills.perception.support`: tables, shelf boards, floor, walls),
what stands off them is grouped into solids (:mod:`vlaskills.perception.clusters`)
and each solid is fitted with a box, a cylinder and a sphere
(:mod:`vlaskills.perception.shapes`). Labels: ``box``, ``cylinder``, ``sphere`` or
``object`` (a solid no primitive explains, or one the image border cuts; a flat
patch the border cuts is a piece of a wall or panel and is dropped); the score is
the primitive's share of points on its fitted surface (``object_score`` for an
object). Each detection
carries its mask (``Detections.masks``, full resolution) and, in ``data``: ``shape``,
``centre_m`` (x, y, z) and ``size_m`` (metres, camera optical frame), ``shares``
(every primitive's share) and ``source``.

The detector needs the frame's depth and intrinsics: it takes the optional
``frame`` keyword of :meth:`vlaskills.backends.Detector.detect` (see
:func:`vlaskills.backends.detect_frame`); without depth it raises
:class:`~vlaskills.failures.InputError` with code NO_DEPTH. Work runs at
1/``stride_px`` resolution, or finer for a far or small scene (``min_width_px``);
masks are brought back to full resolution against the full depth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..failures import FailureCode, InputError
from ..hints import Hint
from ..hookspecs import hookimpl
from ..models import ModelStore
from ..perception.clusters import Cluster, ClusterParams, find_clusters
from ..perception.decimate import block_depth, block_intrinsics
from ..perception.pieces import PieceParams, surface_piece
from ..perception.rejoin import rejoin
from ..perception.shapes import (
    SHAPES,
    ShapeEstimate,
    ShapeParams,
    classify_shapes,
    face_in_plane,
    in_plane,
    rectangularity,
)
from ..perception.support import (
    SupportParams,
    Surface,
    check_ranges,
    depth_noise_at_1m,
    find_supports,
    pixel_rays,
    where32,
)
from ..timing import RunContext
from ..types import CameraIntrinsics, Detections, Frame

__all__ = ["DepthObjectDetector", "DepthObjectsParams", "DepthObjectsResult"]


# the sub-parameters whose names differ in this section, per builder
_FLAT_NAMES = {
    "support_params": {"band_m": "surface_band_m", "min_area_m2": "min_surface_area_m2"},
    "cluster_params": {},
    "shape_params": {"band_m": "shape_band_m"},
    "piece_params": {},
}


_MIN_FACE_POINTS = 10  # fewer points on a box's main face: too few for its plane


@dataclass(frozen=True)
class DepthObjectsParams:
    """Config section ``detector.depth_objects`` (metres, degrees, pixels)."""

    # the depth is worked on in stride x stride blocks, at an odd stride one robust
    # reading of each (perception/decimate.py; 3: 214x160 for VGA, better under noise
    # and 0.7 of stride 2's time; at an even stride one reading of each,
    # docs/depth_objects.md)
    stride_px: int = 3
    # ... and finer while the thinnest part kept (min_width_m) at the median depth spans
    # fewer than this many working pixels (0: always stride_px)
    min_width_px: int = 5
    min_depth: float = 0.1  # metres; nearer readings are sensor artefacts
    max_depth: float = 10.0  # metres; farther readings are not used
    up: tuple[float, ...] = (0.0, -1.0, 0.0)  # the world's up in the camera frame (a guess)
    max_surfaces: int = 6  # support planes taken, largest first
    surface_band_m: float = 0.01  # a support is flat to this (real boards, floors)
    min_surface_area_m2: float = 0.15  # a support covers at least this much
    jump_m: float = 0.005  # depth step between neighbours that always keeps them together
    max_incidence_deg: float = 75.0  # surfaces seen more obliquely may split
    min_width_m: float = 0.04  # thinner parts (frames, lips, legs) join no solid
    min_size_m: float = 0.02  # smaller solids are specks
    max_size_m: float = 0.8  # larger solids are scene structure
    shape_band_m: float = 0.005  # a real surface departs this far from its ideal solid
    min_share: float = 0.8  # a primitive must explain this share of the points
    size_tolerance: float = 0.35  # fitted diameter vs visible width
    object_score: float = 0.5  # score of a solid no primitive explains
    min_behind_share: float = 0.25  # a flat solid's surround lies this much behind it
    max_growth: float = 2.0  # a flat cluster whose plane grows this much is a surface piece
    # a box's main face fills this much of its minimum-area rectangle (a rectangle: 1;
    # an ellipse: 0.79); a less rectangular "box" is an object
    min_rectangularity: float = 0.87

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "stride_px": (1, 8),
                "min_width_px": (0, 100),
                "min_depth": (0.0, 1000.0),
                "max_depth": (0.0, 1000.0),
                "min_rectangularity": (0.0, 1.0),
            },
        )
        if len(self.up) != 3 or not all(math.isfinite(v) for v in self.up):
            raise ValueError(f"up: expected [x, y, z], 3 finite numbers, got {list(self.up)}")
        if not any(self.up):
            raise ValueError("up: expected a non-zero vector, got [0, 0, 0]")
        for build in (
            self.support_params,
            self.cluster_params,
            self.shape_params,
            self.piece_params,
        ):
            try:  # every sub-range is checked on construction, named by this section's key
                build()
            except ValueError as exc:
                inner, _, reason = str(exc).partition(": ")
                names = _FLAT_NAMES[build.__name__]
                raise ValueError(f"{names.get(inner, inner)}: {reason}") from exc

    def support_params(self) -> SupportParams:
        return SupportParams(
            max_surfaces=self.max_surfaces,
            band_m=self.surface_band_m,
            min_area_m2=self.min_surface_area_m2,
            board_span_m=self.max_size_m,  # wider than any object: structure
        )

    def cluster_params(self) -> ClusterParams:
        return ClusterParams(
            jump_m=self.jump_m,
            max_incidence_deg=self.max_incidence_deg,
            min_width_m=self.min_width_m,
            min_size_m=self.min_size_m,
            max_size_m=self.max_size_m,
        )

    def piece_params(self) -> PieceParams:
        return PieceParams(min_behind_share=self.min_behind_share, max_growth=self.max_growth)

    def shape_params(self) -> ShapeParams:
        return ShapeParams(
            band_m=self.shape_band_m,
            min_share=self.min_share,
            size_tolerance=self.size_tolerance,
            object_score=self.object_score,
        )


@dataclass(frozen=True, eq=False)
class DepthObjectsResult:
    """What one pass found: the detections, and the supports and noise behind them."""

    detections: Detections
    surfaces: tuple[Surface, ...]
    noise_at_1m_m: float
    up: np.ndarray | None


def _working(
    frame: Frame, stride: int, p: DepthObjectsParams
) -> tuple[np.ndarray, np.ndarray, CameraIntrinsics]:
    """The depth worked on (metres, 0: no reading), its valid readings and intrinsics:
    at stride 1 the frame's depth within [min_depth, max_depth]; at an odd stride one
    robust reading per stride x stride block (:mod:`.decimate`); at an
    even one every stride-th reading (the lower middle of four readings leans to the
    nearer side: on Middlebury's shelf, 2 x 2 medians lost cartons that one reading of
    four keeps)."""
    assert frame.depth is not None and frame.intrinsics is not None
    full = frame.depth
    valid = np.isfinite(full) & (full >= p.min_depth) & (full <= p.max_depth)
    if stride == 1:
        return where32(valid, full), valid, frame.intrinsics
    if stride % 2 == 0:  # an even block has no middle reading: one reading of each
        k = frame.intrinsics
        ok = np.ascontiguousarray(valid[::stride, ::stride])
        depth = where32(ok, np.ascontiguousarray(full[::stride, ::stride]))
        h, w = depth.shape
        return (
            depth,
            ok,
            CameraIntrinsics(k.fx / stride, k.fy / stride, k.cx / stride, k.cy / stride, w, h),
        )
    depth = block_depth(full, valid, stride)
    k = block_intrinsics(frame.intrinsics, stride, *depth.shape)
    return depth, depth > 0, k


def _stride(frame: Frame, p: DepthObjectsParams) -> int:
    """The working stride: ``stride_px``, or finer so that ``min_width_m`` at the
    scene's median depth spans ``min_width_px`` working pixels (a far or small scene,
    Middlebury's shelf at 3.6 m, keeps its 45 x 25 px boxes; a table at 1 m is worked
    on at the coarsest stride)."""
    assert frame.depth is not None and frame.intrinsics is not None
    if p.min_width_px <= 0:
        return p.stride_px
    sample = frame.depth[::8, ::8]
    sample = sample[np.isfinite(sample) & (sample >= p.min_depth) & (sample <= p.max_depth)]
    if sample.size == 0:
        return p.stride_px
    z = float(np.median(sample))
    width_px = p.min_width_m * frame.intrinsics.fx / z
    return int(min(p.stride_px, max(1, math.floor(width_px / p.min_width_px))))


def _scene_up(surfaces: Sequence[Surface], hint: np.ndarray) -> np.ndarray | None:
    """The normal of the horizontal support with the most readings, turned to the hint's
    side; else None. Readings, not metric area: a board seen at a grazing angle covers
    much area in few readings, and its normal is the least certain."""
    flat = [s for s in surfaces if s.kind == "horizontal"]
    if not flat:
        return None
    normal = max(flat, key=lambda s: int(np.count_nonzero(s.mask))).normal
    return np.asarray(normal if normal @ hint >= 0 else -normal)


def _full_mask(
    cluster: Cluster,
    frame: Frame,
    small: np.ndarray,
    stride: int,
    jump: float,
    out: np.ndarray | None = None,
) -> tuple[np.ndarray, tuple[int, int, int, int] | None]:
    """The cluster's (H, W) mask at full resolution: each full pixel takes the working
    pixel it falls in, kept where its own depth agrees with that pixel's within ``jump``.
    Written into ``out`` (all False) when given. With it: the mask's pixel box (x1, y1,
    x2 + 1, y2 + 1), None when no pixel is kept."""
    assert frame.depth is not None
    h, w = frame.depth.shape
    sw = small.shape[1]
    x1, y1, x2, y2 = (int(v) for v in cluster.xyxy)
    # the cluster's working pixels, within its own box only
    rows, cols = np.divmod(cluster.pixels, sw)
    crop = np.zeros((y2 - y1, x2 - x1), bool)
    crop[rows - y1, cols - x1] = True
    ys = slice(y1 * stride, min(y2 * stride, h))
    xs = slice(x1 * stride, min(x2 * stride, w))
    zc = small[y1:y2, x1:x2]
    up_mask = np.repeat(np.repeat(crop, stride, 0), stride, 1)
    up_z = np.repeat(np.repeat(zc, stride, 0), stride, 1)
    sub = frame.depth[ys, xs]
    hh, ww = sub.shape
    keep = up_mask[:hh, :ww] & (sub > 0) & (np.abs(sub - up_z[:hh, :ww]) <= jump + 0.02 * sub)
    if out is None:
        out = np.zeros((h, w), bool)
    out[ys, xs] = keep
    rows_kept = np.flatnonzero(keep.any(axis=1))
    if len(rows_kept) == 0:
        return out, None
    cols_kept = np.flatnonzero(keep.any(axis=0))
    x0, y0 = xs.start, ys.start
    box = (
        x0 + int(cols_kept[0]),
        y0 + int(rows_kept[0]),
        x0 + int(cols_kept[-1]) + 1,
        y0 + int(rows_kept[-1]) + 1,
    )
    return out, box


def _unnamed(cluster: Cluster, params: ShapeParams) -> ShapeEstimate:
    points = cluster.points
    return ShapeEstimate(
        "object", params.object_score, points.mean(axis=0), np.ptp(points, axis=0), np.eye(3)
    )


def _flat(points: np.ndarray, params: ShapeParams, noise_at_1m: float) -> bool:
    """Whether one plane holds ``min_share`` of the points within the shape tolerance."""
    centre = points.mean(axis=0)
    d = points - centre
    normal = np.linalg.eigh(d.T @ d)[1][:, 0]
    tol = params.tolerance(points, noise_at_1m)
    return bool(np.mean(np.abs(d @ normal) <= tol) >= params.min_share)


def _inside(xyxy: tuple[float, float, float, float], width: int, height: int) -> bool:
    """Whether a box leaves a pixel to the image border on every side: a solid the border
    cuts shows an unknown part of itself, so its shape is not named (it is an object)."""
    x1, y1, x2, y2 = xyxy
    return x1 > 0 and y1 > 0 and x2 < width and y2 < height


def _dominant_face(cluster: Cluster, estimate: ShapeEstimate) -> np.ndarray:
    """Indices into ``cluster.points`` of the fitted cuboid's face holding the most."""
    q = (cluster.points - estimate.centre) @ estimate.axes
    gap = np.abs(np.abs(q) - estimate.size / 2)  # distance to each pair of faces
    axis = np.argmin(gap, axis=1)
    side = np.take_along_axis(q, axis[:, None], 1)[:, 0] > 0
    face = axis * 2 + side
    return np.flatnonzero(face == np.argmax(np.bincount(face, minlength=6)))


@dataclass(frozen=True, eq=False)
class _Pass:
    """What one detection pass knows while it names its clusters: the working depth
    (H, W) and its rays, the focal length (working pixels), the parameters, the
    scene's up (None: unknown) and the measured depth noise at 1 m."""

    depth: np.ndarray
    rays: np.ndarray
    focal: float
    params: DepthObjectsParams
    shape_params: ShapeParams
    up: np.ndarray | None
    noise: float


@dataclass(frozen=True, eq=False)
class _Solid:
    """A cluster that is no piece of a surface: whether it is flat, and whether the
    image border leaves it whole (then its shape is fitted and named)."""

    cluster: Cluster
    flat: bool
    whole: bool


def _piece(cluster: Cluster, index: np.ndarray | slice, flat: bool, scene: _Pass) -> bool:
    """Whether the cluster's points at ``index`` are a piece of a larger surface
    (:mod:`.pieces`); a flat cluster's surround is tested too."""
    measured = cluster.pixels[scene.depth.reshape(-1)[cluster.pixels] > 0]  # the points' pixels
    return surface_piece(
        measured[index],
        cluster.points[index],
        cluster.xyxy,
        scene.depth,
        scene.rays,
        scene.focal,
        band_m=scene.shape_params.band_m,
        noise_at_1m=scene.noise,
        params=scene.params.piece_params(),
        behind=flat,
    ).piece


def _screen(cluster: Cluster, scene: _Pass) -> _Solid | None:
    """The cluster as a solid, or None when it is a piece of a surface.

    A flat cluster the image border cuts is a piece of a wall or panel. Inside, a flat
    one must stand off its surround and end at its own edges (:mod:`.pieces`: shelf
    lips and patches of a back panel between objects do not).
    """
    h, w = scene.depth.shape
    whole = _inside(cluster.xyxy, w, h)
    flat = _flat(cluster.points, scene.shape_params, scene.noise)
    if flat and (not whole or _piece(cluster, slice(None), True, scene)):
        return None
    return _Solid(cluster, flat, whole)


def _named(solid: _Solid, estimate: ShapeEstimate, scene: _Pass) -> ShapeEstimate | None:
    """The fitted shape, checked where it says box: a two-faced "box" whose main face
    is flush with a larger surface is a board's edge (its top and its lip: None), and a
    box's main face must be a rectangle (else an object)."""
    if estimate.shape != "box":
        return estimate
    cluster, points = solid.cluster, solid.cluster.points
    if not solid.flat:
        face = _dominant_face(cluster, estimate)
        if len(face) >= _MIN_FACE_POINTS and _piece(cluster, face, False, scene):
            return None
    tol = scene.shape_params.tolerance(points, scene.noise)
    outline = in_plane(points, tol) if solid.flat else face_in_plane(estimate, points, tol)
    if rectangularity(outline) < scene.params.min_rectangularity:
        return _unnamed(cluster, scene.shape_params)  # flat or boxy, but not a box's face
    return estimate


def _solids(
    clusters: Sequence[Cluster], scene: _Pass, fitted: dict[tuple[int, int], ShapeEstimate]
) -> list[tuple[Cluster, ShapeEstimate]]:
    """Each cluster that is a solid, with its shape: the surface pieces dropped, the
    whole ones fitted in one batch (the rejoin step's fits, in ``fitted``, reused) and
    named, the ones the border cuts "object"."""
    solids = [s for s in (_screen(c, scene) for c in clusters) if s is not None]
    todo = [s.cluster for s in solids if s.whole and _key(s.cluster.pixels) not in fitted]
    estimates = classify_shapes(
        [c.points for c in todo], scene.shape_params, up=scene.up, noise_at_1m=scene.noise
    )
    fitted.update((_key(c.pixels), e) for c, e in zip(todo, estimates, strict=True))
    out = []
    for s in solids:
        if not s.whole:
            out.append((s.cluster, _unnamed(s.cluster, scene.shape_params)))
        elif (named := _named(s, fitted[_key(s.cluster.pixels)], scene)) is not None:
            out.append((s.cluster, named))
    return out


def _key(pixels: np.ndarray) -> tuple[int, int]:
    """A cluster's identity by its pixels (their count and index sum): the same pixels
    in the same order give the same points, so the same fit."""
    return len(pixels), int(pixels.sum())


def _rejoined(
    clusters: list[Cluster],
    depth: np.ndarray,
    focal: float,
    p: DepthObjectsParams,
    shape_params: ShapeParams,
    up: np.ndarray | None,
    noise: float,
    fitted: dict[tuple[int, int], ShapeEstimate],
) -> list[Cluster]:
    """Pieces of one solid that noise cut apart joined again (:mod:`.rejoin`): the
    same jump rule as the clusters' edges, and one named primitive for the union."""
    slope = math.tan(math.radians(p.max_incidence_deg)) / max(focal, 1e-6)

    def jump(z: float) -> float:
        return p.jump_m + slope * z + 3 * math.sqrt(2) * noise * z * z

    def fit_all(clouds: list[tuple[np.ndarray, np.ndarray]]) -> list[ShapeEstimate]:
        # (pixels, points) each; kept in ``fitted``: the shapes stage reuses every fit
        todo = {_key(pixels): points for pixels, points in clouds if _key(pixels) not in fitted}
        estimates = classify_shapes(list(todo.values()), shape_params, up=up, noise_at_1m=noise)
        fitted.update(zip(todo, estimates, strict=True))
        return [fitted[_key(pixels)] for pixels, _ in clouds]

    def fits(pairs: list[tuple[Cluster, Cluster, np.ndarray]]) -> list[bool]:
        small = []  # the union no larger than an object
        for _, _, points in pairs:
            k = len(points) // 50
            part = np.partition(points, (k, len(points) - 1 - k), axis=0)
            small.append(float((part[len(points) - 1 - k] - part[k]).max()) <= p.max_size_m)
        clouds = []
        for (a, b, points), ok in zip(pairs, small, strict=True):
            if ok:
                clouds += [(np.concatenate([a.pixels, b.pixels]), points)]
                clouds += [(c.pixels, c.points) for c in (a, b)]
        estimates = iter(fit_all(clouds))
        out = []
        for ok in small:
            if not ok:
                out.append(False)
                continue
            union, *own = next(estimates), next(estimates), next(estimates)
            best_own = [max(e.shares.values(), default=0.0) for e in own]
            # the union explained as well as its pieces: two objects side by side are not
            out.append(
                union.shape != "object" and union.score >= min(best_own) - shape_params.share_margin
            )
        return out

    return rejoin(clusters, depth, jump=jump, fits=fits)


class DepthObjectDetector:
    """Boxes, cylinders, spheres and other solids standing off the scene's surfaces."""

    vocabulary: tuple[str, ...] | None = SHAPES
    requires_depth = True  # every call needs the frame's depth (no zoom tiles: RGB crops)

    def __init__(self, params: DepthObjectsParams | None = None, models: ModelStore | None = None):
        self.params = params or DepthObjectsParams()

    def load(self) -> None:
        """Nothing to load: no model."""

    def detect(
        self,
        rgb: np.ndarray,
        *,
        prompts: Sequence[str] | None = None,
        timings: RunContext | None = None,
        frame: Frame | None = None,
    ) -> Detections:
        """Detections of ``frame`` (its depth and intrinsics); ``rgb`` is not used.

        Raises InputError (code NO_DEPTH) when the frame has no depth or intrinsics.
        """
        if frame is None or frame.depth is None or frame.intrinsics is None:
            raise InputError(
                "the depth_objects detector needs a depth image and camera intrinsics",
                hints=[
                    Hint.fix_input(
                        "pass a frame with depth and intrinsics, or choose an RGB detector",
                        "depth",
                    ),
                ],
                code=FailureCode.NO_DEPTH,
            )
        return self.run(frame, timings=timings).detections

    def run(self, frame: Frame, *, timings: RunContext | None = None) -> DepthObjectsResult:
        """The detections with the supports and noise found on the way."""
        p = self.params
        ctx = timings or RunContext()
        stride = _stride(frame, p)
        with ctx.stage("depth_supports"):
            depth, valid, k = _working(frame, stride, p)
            rays = pixel_rays(k, *depth.shape)
            hint = np.asarray(p.up, np.float64) / np.linalg.norm(p.up)
            surfaces = find_supports(depth, k, p.support_params(), valid=valid, up=hint, rays=rays)
            # the noise measured on the largest surface, else on the whole image
            noise = (
                max(surfaces, key=lambda s: s.area_m2).noise_at_1m_m
                if surfaces
                else depth_noise_at_1m(depth, valid)
            )
        with ctx.stage("depth_clusters"):
            free = valid.copy()
            for s in surfaces:
                free &= ~s.mask
            clusters = find_clusters(
                depth, free, rays, p.cluster_params(), noise_at_1m=noise, focal=k.fx
            )
            up = _scene_up(surfaces, hint)
            shape_params = p.shape_params()
            fitted: dict[tuple[int, int], ShapeEstimate] = {}
            clusters = _rejoined(clusters, depth, k.fx, p, shape_params, up, noise, fitted)
        with ctx.stage("depth_shapes"):
            scene = _Pass(depth, rays, k.fx, p, shape_params, up, noise)
            solids, estimates = [], []
            for cluster, estimate in _solids(clusters, scene, fitted):
                solids.append(cluster)
                estimates.append(estimate)
            # every mask written straight into the detections' (N, H, W) stack
            assert frame.depth is not None
            stack = np.zeros((len(solids), *frame.depth.shape), bool)
            found = [
                _full_mask(c, frame, depth, stride, p.jump_m, out=stack[i])[1]
                for i, c in enumerate(solids)
            ]
        keep = [i for i, box in enumerate(found) if box is not None]
        boxes = [found[i] for i in keep]
        chosen = [estimates[i] for i in keep]
        detections = Detections(
            xyxy=np.array(boxes, np.float32).reshape(-1, 4),
            scores=np.array([e.score for e in chosen], np.float32),
            labels=tuple(e.shape for e in chosen),
            masks=stack if len(keep) == len(stack) else stack[keep],
            data={
                "source": ("depth_objects",) * len(keep),
                "shape": tuple(e.shape for e in chosen),
                "centre_m": tuple(tuple(round(float(x), 4) for x in e.centre) for e in chosen),
                "size_m": tuple(tuple(round(float(x), 4) for x in e.size) for e in chosen),
                "shares": tuple(e.shares for e in chosen),
            },
        )
        return DepthObjectsResult(detections, tuple(surfaces), noise, up)


@hookimpl
def register_detectors(register: Any) -> None:
    register(
        "depth_objects",
        DepthObjectDetector,
        params=DepthObjectsParams,
        description="class-agnostic boxes, cylinders, spheres and objects from depth (no model)",
    )
