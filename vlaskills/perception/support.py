"""Support surfaces in a depth image: tables, shelf boards, floor, walls and back panels.

Classic tabletop perception: the large planes of a scene are found first, and what
stands off them is an object candidate (:mod:`.clusters`). :func:`find_supports`
runs sequential RANSAC on a grid sample of the back-projected depth, largest plane
first, and gives each plane its inlier mask over the full image.

The inlier band grows with depth as a stereo / structured-light sensor's noise does
(sigma(z) = ``noise_at_1m_m`` * z**2, Khoshelham and Elberink 2012): the prior band
is ``band_m`` + 3 sigma(z). After each RANSAC winner the plane is refit by least
squares and the noise is *measured* on its inliers (the robust spread of residual /
z**2); the final band is 3 measured sigmas, floored at ``band_m`` and capped at the
prior, so precise depth (ground-truth, rendered) gets a tight band and the bottom
of an object standing on a board is not swallowed by the board.

A plane counts as a surface when its inliers cover at least ``min_area_m2`` of
metric area (each pixel covers (z / f)**2 / |cos(incidence)| square metres) in
connected pieces of at least ``min_piece_share`` of that each: a table, a shelf
board or a wall does; a box face, even a large one, does not, and neither does a
band of noisy readings that a horizontal plane cuts through several objects.
A plane that is not horizontal must also be the farthest thing where it is seen (a
wall, a back panel): at most ``max_behind_share`` of the readings within ``RING_M``
around its inliers may lie behind it. A shelf's front frame and the box fronts flush
with it are coplanar and large, but the back panel shows behind them: they are left
to the objects.
``kind`` says how the plane lies relative to ``up`` (a camera-frame unit vector,
the world's up when the robot knows its camera pose; by default the camera's -y):
"horizontal" (table, board, floor) within ``horizontal_deg``, "vertical" (wall,
back panel, door) within ``horizontal_deg`` of perpendicular, else "inclined".

Points are metres in the camera optical frame (x right, y down, z forward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..types import CameraIntrinsics

__all__ = [
    "SupportParams",
    "Surface",
    "check_ranges",
    "depth_noise_at_1m",
    "find_supports",
    "pixel_rays",
    "where32",
]

MAD_TO_SIGMA = 1.4826  # MAD of a Gaussian times this is its standard deviation
_MIN_SAMPLE = 200  # fewer valid grid samples left: stop looking for planes
RING_M = 0.03  # a plane's surround, for telling a wall from a frame in front of one


def check_ranges(params: object, ranges: dict[str, tuple[float, float]]) -> None:
    """Raise ValueError naming the field when a parameter is outside its [lo, hi] range."""
    for f in fields(params):  # type: ignore[arg-type]
        if f.name not in ranges:
            continue
        value = getattr(params, f.name)
        lo, hi = ranges[f.name]
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not ok or not math.isfinite(value) or not lo <= value <= hi:
            raise ValueError(f"{f.name}: expected a number in [{lo:g}, {hi:g}], got {value!r}")


@dataclass(frozen=True)
class SupportParams:
    """How support surfaces are found (every threshold in metres or degrees)."""

    max_surfaces: int = 6  # planes taken, largest first: table, floor, walls, boards
    band_m: float = 0.01  # inlier band floor (half-width): real boards and floors are flat to ~1 cm
    noise_at_1m_m: float = 0.0  # depth sigma at 1 m (grows as z**2); 0: measured per image
    max_noise_at_1m_m: float = 0.01  # a measured sigma is capped here (a very noisy sensor)
    min_area_m2: float = 0.15  # a surface covers at least this (a box face, 0.4 x 0.3, not)
    stride_px: int = 4  # RANSAC samples every stride-th pixel in both directions
    iterations: int = 60  # plane hypotheses per surface
    sample_reach_px: float = 40.0  # a hypothesis' 2nd and 3rd points lie this close to its 1st
    horizontal_deg: float = 45.0  # normal within this of up: horizontal (a camera pitched
    # down by up to 45 degrees still sees its table as horizontal with the default up)
    max_behind_share: float = 0.1  # a wall has at most this share of its surround behind it
    min_piece_share: float = 0.25  # a surface's connected pieces cover this share of min area
    # at least this share of a piece's readings have their local normal within
    # facing_deg of the plane's (a slab the plane cuts through sloped surfaces: few)
    min_facing_share: float = 0.4
    facing_deg: float = 30.0
    # a narrow board: a horizontal plane spanning at least board_span_m (0: off) is a
    # surface from board_area_m2 on (a shelf board seen edge-on covers little area, but
    # spans wider than any object; a box's top face does not)
    board_span_m: float = 0.0
    board_area_m2: float = 0.03
    seed: int = 0  # RANSAC draws are deterministic for a given seed

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "max_surfaces": (0, 32),
                "band_m": (0.0001, 0.2),
                "noise_at_1m_m": (0.0, 0.1),
                "max_noise_at_1m_m": (0.0, 0.1),
                "min_area_m2": (0.0001, 1000.0),
                "stride_px": (1, 32),
                "iterations": (1, 10_000),
                "sample_reach_px": (1.0, 10_000.0),
                "horizontal_deg": (0.0, 90.0),
                "max_behind_share": (0.0, 1.0),
                "min_piece_share": (0.0, 1.0),
                "min_facing_share": (0.0, 1.0),
                "facing_deg": (0.0, 90.0),
                "board_span_m": (0.0, 100.0),
                "board_area_m2": (0.0001, 1000.0),
                "seed": (0, 2**32 - 1),
            },
        )


@dataclass(frozen=True, eq=False)
class Surface:
    """A plane n . p + d = 0 (n unit, pointing towards the camera) and its inliers.

    mask: (H, W) bool inlier pixels. area_m2: their metric area. noise_at_1m_m: the
    depth sigma at 1 m measured on the inliers. kind: "horizontal", "vertical" or
    "inclined" relative to the ``up`` given to :func:`find_supports`.
    """

    normal: np.ndarray
    offset: float
    mask: np.ndarray
    area_m2: float
    noise_at_1m_m: float
    kind: str

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) signed distances (metres) of (N, 3) points; positive on the camera's side."""
        return np.asarray(points @ self.normal + self.offset)


def where32(keep: np.ndarray, values: np.ndarray, other: np.ndarray | float = 0.0) -> np.ndarray:
    """``np.where(keep, values, other)`` as float32, bit for bit (NaN, inf and -0 kept),
    by selecting the values' bits with a mask: on an image np.where branches per pixel
    and costs about ten times more."""
    ones = keep.astype(np.uint32)
    np.negative(ones, out=ones)  # True: all 32 bits set; False: none
    out = np.asarray(values, np.float32).view(np.uint32) & ones
    if isinstance(other, np.ndarray):
        out |= np.asarray(other, np.float32).view(np.uint32) & ~ones
    elif other != 0.0 or math.copysign(1.0, other) < 0:
        out |= np.invert(ones, out=ones) & np.float32(other).view(np.uint32)
    return out.view(np.float32)


def pixel_rays(intrinsics: CameraIntrinsics, height: int, width: int) -> np.ndarray:
    """(H, W, 3) float32 rays (x/z, y/z, 1): a pixel's point is ray * depth."""
    u = (np.arange(width, dtype=np.float32) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(height, dtype=np.float32) - intrinsics.cy) / intrinsics.fy
    rays = np.empty((height, width, 3), np.float32)
    rays[..., 0] = u[None, :]
    rays[..., 1] = v[:, None]
    rays[..., 2] = 1.0
    return rays


def plane_through(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane of (N, 3) points: unit normal facing the camera, offset."""
    centre = points.mean(axis=0)
    d = points - centre
    _, vectors = np.linalg.eigh(d.T @ d)  # the smallest-spread direction: 3x3, not N x 3
    normal = vectors[:, 0]
    if normal @ centre > 0:  # the camera (origin) on the positive side
        normal = -normal
    return normal, float(-normal @ centre)


def _hypotheses(
    points: np.ndarray,
    grid_index: np.ndarray,
    cells: np.ndarray,
    rng: np.random.Generator,
    count: int,
    reach: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) unit normals and (M,) offsets of planes through local point triples.

    The first point is drawn from ``points``; the other two lie within ``reach`` grid
    cells of it (``grid_index``: the point index per grid cell, -1 for none), so a
    triple usually lies on one surface even when that surface is a small share of the
    image (a shelf board): local sampling, as in Schnabel et al. 2007.
    """
    gh, gw = grid_index.shape
    first = rng.integers(0, len(points), size=count)
    rc = cells[first]
    picks = [first]
    for _ in range(2):
        off = rng.integers(-reach, reach + 1, size=(count, 2))
        r = np.clip(rc[:, 0] + off[:, 0], 0, gh - 1)
        c = np.clip(rc[:, 1] + off[:, 1], 0, gw - 1)
        picks.append(grid_index[r, c])
    idx = np.stack(picks, axis=1)
    idx = idx[(idx >= 0).all(axis=1)]
    a, b, c3 = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    u, v = b - a, c3 - a
    normals = np.empty_like(u)  # u x v by components: np.cross's own steps, without its wrapper
    normals[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    normals[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    normals[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    norm = np.linalg.norm(normals, axis=1)
    good = norm > 1e-12
    normals = normals[good] / norm[good, None]
    offsets = -np.einsum("ij,ij->i", normals, a[good])
    return normals, offsets


def depth_noise_at_1m(depth: np.ndarray, valid: np.ndarray) -> float:
    """The depth sigma at 1 m (metres) measured on the image itself.

    The second difference along rows, d[u-1] - 2 d[u] + d[u+1], is zero on a plane
    seen edge to edge (to first order) and has sigma sqrt(6) sigma_z where noise is
    white; its 75th percentile of |.| / z**2 (1.15 sigma for a Gaussian) ignores the
    depth edges that a median would not fully reject. Quantised depth whose steps are
    rarer than one pixel in four reads as ~0 here: the band floor covers it.
    """
    d = depth[::2].astype(np.float64)  # every other row is plenty (neighbours along a row)
    valid = valid[::2]
    both = valid[:, :-2] & valid[:, 1:-1] & valid[:, 2:]
    second = (d[:, :-2] - 2 * d[:, 1:-1] + d[:, 2:])[both]
    if second.size < 100:
        return 0.0
    z2 = d[:, 1:-1][both] ** 2
    ratio = np.abs(second) / z2
    k = (3 * len(ratio)) // 4  # the 75th percentile, by partition (a third of its cost)
    return float(np.partition(ratio, k)[k] / 1.15 / math.sqrt(6.0))


def _band(z: np.ndarray, floor: float, noise_at_1m: float) -> np.ndarray:
    return np.asarray(floor + 3.0 * noise_at_1m * z * z)


def _kind(normal: np.ndarray, up: np.ndarray, horizontal_deg: float) -> str:
    cos = abs(float(normal @ up))
    if cos >= math.cos(math.radians(horizontal_deg)):
        return "horizontal"
    if cos <= math.sin(math.radians(horizontal_deg)):
        return "vertical"
    return "inclined"


def _behind_share(
    depth: np.ndarray,
    valid: np.ndarray,
    rays: np.ndarray,
    mask: np.ndarray,
    normal: np.ndarray,
    offset: float,
    focal: float,
) -> float:
    """Share of the readings around a plane's inliers that lie behind the plane.

    A wall or back panel is the farthest thing there: around its inliers the readings
    are nearer (objects) or on it (measured on Middlebury's back panel: 0 of 7,000).
    Coplanar box fronts and a shelf frame are in front of the panel behind them:
    about a third of the readings around them are farther.
    """
    import cv2

    # the surround: readings within RING_M (metres, at the plane's median depth) of it
    reach = int(math.ceil(RING_M * focal / max(float(np.median(depth[mask])), 1e-3)))
    size = 2 * max(reach, 2) + 1
    ring = cv2.dilate(mask.astype(np.uint8), np.ones((size, size), np.uint8)).astype(bool)
    ring &= valid & ~mask
    if not ring.any():
        return 0.0
    toward = rays[ring] @ normal.astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        z_plane = np.where(toward < 0, -offset / toward, np.inf)
    z = depth[ring]
    margin = 0.02 + 0.02 * z  # metres: clearly off the plane, not its noise
    return float(np.count_nonzero(z > z_plane + margin)) / len(z)


_NORMAL_WINDOW_PX = 5  # depth averaged over this window before differencing


def _local_normals(
    rays: np.ndarray, depth: np.ndarray, valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Surface normals from the depth on every other pixel: (nx, ny, nz, length), each
    (ceil(H / 2), ceil(W / 2)) float32, the normal not normalised (``length`` 0: unknown).

    The depth is averaged over a 5 x 5 window of readings (missing ones left out),
    and the normal is the cross product of the point differences two pixels to either
    side along a row and down a column: noise of 1 cm at 1.5 m still leaves it within
    ~10 degrees. Across a depth edge it is meaningless; no surface is tested there.
    """
    import cv2

    k = (_NORMAL_WINDOW_PX, _NORMAL_WINDOW_PX)
    weight = cv2.boxFilter(valid.astype(np.float32), -1, k, normalize=False)
    total = cv2.boxFilter(where32(valid, depth), -1, k, normalize=False)
    z = where32(weight > 0, total / np.maximum(weight, 1.0))
    # on every other pixel each way (a piece's share of facing readings needs no more)
    sub = z[::2, ::2]
    h, w = sub.shape
    pu = [np.zeros((h, w), np.float32) for _ in range(3)]  # along the row
    pv = [np.zeros((h, w), np.float32) for _ in range(3)]  # down the column
    for c in range(3):
        p = rays[::2, ::2, c] * sub
        pu[c][:, 1:-1] = p[:, 2:] - p[:, :-2]  # two full pixels to either side
        pv[c][1:-1] = p[2:] - p[:-2]
    nx = pu[1] * pv[2] - pu[2] * pv[1]
    ny = pu[2] * pv[0] - pu[0] * pv[2]
    nz = pu[0] * pv[1] - pu[1] * pv[0]
    return nx, ny, nz, np.sqrt(nx * nx + ny * ny + nz * nz)


def _span(rays: np.ndarray, depth: np.ndarray, mask: np.ndarray) -> float:
    """The largest extent (metres, 2nd to 98th percentile along the points' main axis)
    of the masked readings."""
    points = (rays[mask] * depth[mask][:, None]).astype(np.float64)
    if len(points) < 10:
        return 0.0
    centred = points - points.mean(axis=0)
    axis = np.linalg.eigh(centred.T @ centred)[1][:, 2]
    along = centred @ axis
    k = len(along) // 50
    part = np.partition(along, (k, len(along) - 1 - k))
    return float(part[len(along) - 1 - k] - part[k])


def find_supports(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    params: SupportParams = SupportParams(),
    *,
    valid: np.ndarray | None = None,
    up: np.ndarray | tuple[float, float, float] = (0.0, -1.0, 0.0),
    rays: np.ndarray | None = None,
) -> list[Surface]:
    """The scene's large planes, largest first (at most ``params.max_surfaces``).

    depth: (H, W) float32 metres (0 or non-finite: no reading). valid: (H, W) bool
    pixels to consider (default: finite, > 0). rays: :func:`pixel_rays` for this
    image, when the caller has them. Deterministic for a given ``params.seed``.
    """
    import cv2

    h, w = depth.shape
    if valid is None:
        valid = np.isfinite(depth) & (depth > 0)
    if rays is None:
        rays = pixel_rays(intrinsics, h, w)
    up_vector = np.asarray(up, dtype=np.float64)
    up_vector = up_vector / np.linalg.norm(up_vector)
    rng = np.random.default_rng(params.seed)
    prior = params.noise_at_1m_m or min(depth_noise_at_1m(depth, valid), params.max_noise_at_1m_m)
    s = params.stride_px
    grid_valid = valid[::s, ::s]
    grid_points = (rays[::s, ::s] * np.where(grid_valid, depth[::s, ::s], 0)[..., None])[grid_valid]
    grid_points = grid_points.astype(np.float64)
    grid_cells = np.argwhere(grid_valid)  # (N, 2) row, col of each grid point
    grid_index = np.full(grid_valid.shape, -1, dtype=np.int64)
    grid_index[grid_valid] = np.arange(len(grid_points))
    reach = max(2, int(round(params.sample_reach_px / s)))
    # per-plane work is dense over the image: a ray's dot with a normal is separable,
    # n . (x/z, y/z, 1) = n0 x/z (per column) + n1 y/z (per row) + n2, so no gathers
    z_img = where32(valid, depth)
    ray_u, ray_v = rays[0, :, 0], rays[:, 0, 1]
    ray_norm = np.sqrt(ray_u[None, :] ** 2 + ray_v[:, None] ** 2 + 1.0)
    pixel_area = (z_img / intrinsics.fx) * (z_img / intrinsics.fy)
    cell = s * s / (intrinsics.fx * intrinsics.fy)  # a grid sample's area at 1 m, facing
    free_all = valid.copy()
    remaining = np.ones(len(grid_points), dtype=bool)
    surfaces: list[Surface] = []
    # a plane needs at least this many grid samples to reach min_area_m2 at the median depth
    z_typical = float(np.median(grid_points[:, 2])) if len(grid_points) else 1.0
    min_samples = params.min_area_m2 / ((z_typical * s) ** 2 / (intrinsics.fx * intrinsics.fy))
    smallest = (
        min(params.min_area_m2, params.board_area_m2)
        if params.board_span_m
        else (params.min_area_m2)
    )
    local_normals: tuple[np.ndarray, ...] | None = None  # when the first plane is tested
    cos_facing = math.cos(math.radians(params.facing_deg))
    for _ in range(params.max_surfaces * 2):  # a few misses allowed (a winner too small)
        if len(surfaces) >= params.max_surfaces:
            break
        pts = grid_points[remaining]
        if len(pts) < max(_MIN_SAMPLE, 0.25 * min_samples):
            break
        local_index = np.full_like(grid_index, -1)
        local_index[tuple(grid_cells[remaining].T)] = np.arange(len(pts))
        normals, offsets = _hypotheses(
            pts, local_index, grid_cells[remaining], rng, params.iterations, reach
        )
        if len(normals) == 0:
            break
        # score on a fixed subsample: (hypotheses, points) residual table stays small
        probe = pts[rng.choice(len(pts), size=min(len(pts), 1000), replace=False)]
        band = _band(probe[:, 2], params.band_m, prior)
        counts = (np.abs(normals @ probe.T + offsets[:, None]) <= band).sum(axis=1)
        best = int(np.argmax(counts))
        normal, offset = normals[best], float(offsets[best])
        inl = np.abs(pts @ normal + offset) <= _band(pts[:, 2], params.band_m, prior)
        if inl.sum() < 3:
            break
        noise = prior
        ranges = np.linalg.norm(pts, axis=1)  # per point: the same for every refit
        z2 = pts[:, 2] ** 2
        for _refit in range(3):  # refit, measure the noise on the plane, never widen
            normal, offset = plane_through(pts[inl])
            residual = pts @ normal + offset
            # a depth error e moves a point off the plane by e * cos(incidence): undo it
            cos_inc = np.abs(pts @ normal) / ranges
            axial = np.abs(residual[inl]) / np.maximum(cos_inc[inl], 0.2)
            scaled = axial / z2[inl]
            sigma = MAD_TO_SIGMA * float(np.partition(scaled, len(scaled) // 2)[len(scaled) // 2])
            noise = min(sigma, noise)
            inl = np.abs(residual) <= _band(pts[:, 2], params.band_m, noise)
            if inl.sum() < 3:
                break
        taken = np.flatnonzero(remaining)[inl]
        remaining[taken] = False
        # the metric area its grid samples stand for (each covers (z s / f)^2 / cos)
        cos_inc = np.abs(pts[inl] @ normal) / ranges[inl]
        grid_area = float(np.sum(pts[inl, 2] ** 2 / np.maximum(cos_inc, 0.05))) * cell
        if grid_area < 0.5 * smallest:
            break  # RANSAC takes the largest plane first: none left is a surface
        # full-resolution inliers among the pixels no earlier surface took
        n32 = normal.astype(np.float32)
        toward = n32[0] * ray_u[None, :] + n32[1] * ray_v[:, None] + n32[2]  # (H, W)
        dist = np.abs(z_img * toward + offset)
        inside = free_all & (dist <= _band(z_img, params.band_m, noise))
        _, labels = cv2.connectedComponents(inside.astype(np.uint8), connectivity=8)
        # a surface is one sizeable region, not a slab of band through many objects: only
        # pieces of at least min_piece_share of the minimum area count
        incidence = np.abs(toward[inside]) / ray_norm[inside]
        piece_of = labels[inside]
        piece_area = np.bincount(piece_of, weights=pixel_area[inside] / np.maximum(incidence, 0.05))
        kind = _kind(normal, up_vector, params.horizontal_deg)
        need = params.min_area_m2
        if kind == "horizontal" and params.board_span_m:
            need = min(need, params.board_area_m2)
        big = piece_area >= params.min_piece_share * need
        # a surface lies along its plane; a slab that the plane cuts through sloped
        # surfaces does not (a seat, a tank and a shelf lip at one height are no board,
        # however long the slab runs): most of a piece's readings must face as it does
        if local_normals is None:
            local_normals = _local_normals(rays, z_img, valid)
        nx, ny, nz, length = local_normals
        along = np.abs(n32[0] * nx + n32[1] * ny + n32[2] * nz)
        sampled = inside[::2, ::2]
        facing = (along >= cos_facing * length)[sampled] & (length[sampled] > 0)
        sampled_piece = labels[::2, ::2][sampled]
        share = np.bincount(sampled_piece, weights=facing, minlength=len(big)) / np.maximum(
            np.bincount(sampled_piece, minlength=len(big)), 1
        )
        big &= share >= params.min_facing_share
        big[0] = False
        area = float(piece_area[big].sum())
        if area < need:
            continue  # too small: an object face, not a surface
        if area < params.min_area_m2:
            # a board: only its pieces that each span wider than any object (the tops of
            # a box and a bottle at one height are two pieces, each object-sized)
            for piece in np.flatnonzero(big):
                if _span(rays, z_img, labels == piece) < params.board_span_m:
                    big[piece] = False
            area = float(piece_area[big].sum())
            if area < need:
                continue
        mask = inside & np.take(big, labels)
        inside = mask
        if kind != "horizontal" and _behind_share(
            depth, valid, rays, mask, normal, offset, intrinsics.fx
        ) > (params.max_behind_share):
            continue  # in front of what lies around it: a frame or flush faces, not a wall
        free_all &= ~inside
        surfaces.append(
            Surface(
                normal=normal,
                offset=offset,
                mask=mask,
                area_m2=area,
                noise_at_1m_m=noise,
                kind=kind,
            )
        )
    return surfaces
