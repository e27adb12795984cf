"""Object candidates: the depth pixels off every support surface, grouped into solids.

Connected components on the depth image (4-neighbours) with a depth-discontinuity
rule: two neighbouring pixels belong together when their depths differ by at most

    jump(z) = jump_m + tan(max_incidence_deg) * z / f + 3 * sqrt(2) * noise_at_1m * z**2

metres, f the focal length in pixels at the working resolution: the middle term is
the depth step between neighbouring pixels on a surface seen at ``max_incidence_deg``
from its normal (steeper faces may split), so a box a few centimetres in front of a
wall stands apart; the last term is three sigmas of the difference of two noisy
readings. Pixels next to a jump are first left out (so a jump cuts a component even
where noise fills a one-pixel gap), then given back to the neighbouring component
closest in depth within the same rule.

A component is a candidate when it has at least ``min_pixels`` pixels and its
metric extent (2nd to 98th percentile of its points along x, y and z) lies in
[``min_size_m``, ``max_size_m``]: smaller are specks and flying pixels, larger are
scene structure (a motorcycle, a bench) rather than something a hand picks up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .support import check_ranges, where32

__all__ = ["Cluster", "ClusterParams", "find_clusters"]


@dataclass(frozen=True)
class ClusterParams:
    """How off-surface pixels are grouped (metres, pixels at the working resolution)."""

    jump_m: float = 0.005  # depth step always allowed between neighbours
    max_incidence_deg: float = 75.0  # surfaces seen more obliquely than this may split
    min_pixels: int = 20  # fewer pixels: a speck
    min_size_m: float = 0.02  # largest extent below this: a speck
    max_size_m: float = 0.8  # largest extent above this: scene structure, not an object
    min_width_m: float = 0.04  # thinner parts (frames, legs, lips, cables) join no solid
    min_edge_px: int = 8  # discontinuities of fewer connected pixels are noise, not outlines
    merge_ratio: float = 1.5  # parts touching along this share of the smaller's size: one solid
    max_hole_px: int = 6  # missing readings in groups this small are dropouts inside a surface
    fill_neighbours: int = 8  # a missing reading with this many agreeing ones around is filled

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "jump_m": (0.0, 1.0),
                "max_incidence_deg": (0.0, 89.0),
                "min_pixels": (1, 10_000_000),
                "min_size_m": (0.0, 100.0),
                "max_size_m": (0.0, 100.0),
                "min_width_m": (0.0, 1.0),
                "min_edge_px": (1, 10_000),
                "merge_ratio": (0.0, 100.0),
                "max_hole_px": (0, 1_000_000),
                "fill_neighbours": (0, 24),
            },
        )


@dataclass(frozen=True, eq=False)
class Cluster:
    """One candidate: its pixels (flat indices into the image), points and box.

    points: (N, 3) metres, camera optical frame, of the measured ``pixels`` (a filled
    dropout joins a cluster but is no measurement), in their order.
    xyxy: (4,) the pixel box (x1, y1, x2 + 1, y2 + 1). extent_m: (3,) robust x, y, z spans.
    """

    pixels: np.ndarray
    points: np.ndarray
    xyxy: tuple[float, float, float, float]
    extent_m: np.ndarray


_SHIFTS = ((0, 1), (0, -1), (1, 0), (-1, 0))


def _shifted(a: np.ndarray, dy: int, dx: int, fill: float | int) -> np.ndarray:
    """``a`` moved so that out[y, x] = a[y + dy, x + dx] (``fill`` outside)."""
    out = np.full_like(a, fill)
    h, w = a.shape
    ys, yd = (slice(dy, h), slice(0, h - dy)) if dy >= 0 else (slice(0, h + dy), slice(-dy, h))
    xs, xd = (slice(dx, w), slice(0, w - dx)) if dx >= 0 else (slice(0, w + dx), slice(-dx, w))
    out[yd, xd] = a[ys, xs]
    return out


def _across(zz: np.ndarray, thr: np.ndarray) -> np.ndarray:
    """``zz`` averaged over each pixel and its two neighbours down the column (across
    the rows a pass runs along), where all three are readings within ``thr`` of it;
    elsewhere its own reading. A step between two surfaces runs along its edge, so the
    average keeps it while the noise drops by sqrt(3)."""
    up, down = zz[:-2], zz[2:]
    mid = zz[1:-1]
    t = thr[1:-1]
    agree = (up > 0) & (down > 0) & (np.abs(up - mid) <= t) & (np.abs(down - mid) <= t)
    out = np.array(zz, copy=True)
    out[1:-1] = where32(agree & (mid > 0), (up + mid + down) / 3, mid)
    return out


def _edges(z: np.ndarray, thr: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels on either side of a depth discontinuity (0 depth: none).

    A jump: neighbours differ by more than ``thr``. A step: the depth changes by more
    than ``step`` against the slope on both sides while those slopes agree (two
    parallel surfaces, one a little in front: a box set back behind a shelf's lip, or
    a carton's front 15 mm behind the lip it stands on); a crease, where the slope
    itself changes, is not a step. The step is measured on depth averaged along the
    edge (:func:`_across`), so ``step`` is set for sqrt(5/3) sigma(z) of noise.
    """
    edge = np.zeros(z.shape, bool)
    for zz, tt, ss, ee in ((z, thr, step, edge), (z.T, thr.T, step.T, edge.T)):
        # along rows of zz (the transposes are views: the second pass runs down columns)
        n = zz.shape[1]
        a, b = zz[:, :-1], zz[:, 1:]
        cut = (a > 0) & (b > 0) & (np.abs(b - a) > tt[:, :-1])
        ee[:, :-1] |= cut
        ee[:, 1:] |= cut
        zz = _across(zz, tt)
        seen = zz > 0  # once for both spans' four readings
        # a step over one pixel pair, or spread over two (a mixed reading between)
        for span in (1, 2):
            m = n - span - 2
            if m <= 0:
                continue
            zb, zp = zz[:, 0:m], zz[:, 1 : m + 1]
            zs, zf = zz[:, 1 + span : m + 1 + span], zz[:, 2 + span : m + 2 + span]
            before, after = zp - zb, zf - zs
            off = np.abs(zs - zp - span * (before + after) / 2)
            ok = seen[:, 0:m] & seen[:, 1 : m + 1]
            ok &= seen[:, 1 + span : m + 1 + span]
            ok &= seen[:, 2 + span : m + 2 + span]
            step_cut = ok & (off > ss[:, 1 : m + 1]) & (np.abs(before - after) < off / 2)
            for k in range(span + 1):
                ee[:, 1 + k : m + 1 + k] |= step_cut
    return edge


def _fill_dropouts(
    depth: np.ndarray,
    candidates: np.ndarray,
    min_neighbours: int,
    jump_m: float,
    slope: float,
    noise_at_1m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Missing readings amid candidates that agree get their neighbours' mean depth.

    A dark or glossy surface loses readings at random (half of them, for a black mug
    under an active stereo sensor): what is left no longer connects. A missing pixel
    with at least ``min_neighbours`` candidate readings in its 5x5 window, all within
    the jump rule of each other, is taken as a reading of that same surface; at a
    depth edge the readings around a hole disagree and it stays a hole.
    """
    import cv2

    kernel = np.ones((5, 5), np.uint8)
    z = where32(candidates, depth)
    count = cv2.boxFilter(candidates.astype(np.float32), -1, (5, 5), normalize=False)
    total = cv2.boxFilter(z, -1, (5, 5), normalize=False)
    high = cv2.dilate(z, kernel)
    low = cv2.erode(where32(candidates, z, 1e6), kernel)
    agree = high - low <= jump_m + slope * high + 3 * math.sqrt(2) * noise_at_1m * high * high
    fill = ~(depth > 0) & (count >= min_neighbours) & agree
    if not fill.any():
        return depth, candidates
    filled = np.array(depth, dtype=np.float32, copy=True)
    filled[fill] = total[fill] / count[fill]
    return filled, candidates | fill


def _small_holes(valid: np.ndarray, max_px: int) -> np.ndarray:
    """(H, W) bool: missing readings in connected groups of at most ``max_px`` pixels."""
    import cv2

    if max_px <= 0:
        return np.zeros(valid.shape, bool)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(
        (~valid).astype(np.uint8), connectivity=4
    )
    small = stats[:, cv2.CC_STAT_AREA] <= max_px
    small[0] = False
    return np.asarray(np.take(small, np.asarray(labels, np.int32)))


def _open_components(
    core: np.ndarray,
    holes: np.ndarray,
    z: np.ndarray,
    thr: np.ndarray,
    focal: float,
    radius_m: float,
    merge_ratio: float,
) -> tuple[np.ndarray, int]:
    """Components of ``core`` after a metric opening: parts thinner than 2 ``radius_m``
    (a shelf upright, a board's front lip, a chair leg) no longer join the solids they
    touch, and neither does a gap in a cut line narrower than that.

    Seeds are the core pixels at least ``radius_m`` inside it (small ``holes``, missing
    readings, count as inside: dropouts do not thin a solid); each core pixel within
    ``radius_m`` (+1 px) of a seed joins the nearest seed's component where its depth
    could be on that seed's surface (within ``thr``, the neighbours' jump rule, per
    pixel of distance). Noise can split
    a small solid's seeds where its silhouette narrows: two components that touch
    (4-neighbours, no depth edge between) along at least ``merge_ratio`` times the
    smaller one's size (the square root of its area) are one solid again; a solid
    and the lip it stands on, touching through a few pixels, are not.
    """
    import cv2

    inside = cv2.distanceTransform((core | holes).astype(np.uint8), cv2.DIST_L2, 3)
    radius_px = radius_m * focal / np.maximum(z, 1e-6)
    seeds = core & (inside >= radius_px)
    count, seed_labels = cv2.connectedComponents(seeds.astype(np.uint8), connectivity=4)
    if count <= 1:
        return np.zeros(core.shape, np.int32), 1
    dist, nearest = cv2.distanceTransformWithLabels(
        (~seeds).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
    )
    # nearest: 1-based index of the closest seed pixel, in scan order of the seed pixels
    seed_flat = np.flatnonzero(seeds)
    source = np.take(seed_flat, np.maximum(nearest.reshape(-1), 1) - 1)
    label_of = np.take(seed_labels.reshape(-1), source).reshape(core.shape)
    # ... if its depth could lie on the seed's surface: within the jump rule per pixel
    # of distance (a shelf lip's last rows above the floor 40 cm behind are not)
    gap = np.abs(z - np.take(z.reshape(-1), source).reshape(core.shape))
    reached = core & (dist <= radius_px + 1.0) & (gap <= thr * np.maximum(dist, 1.0))
    # np.where(reached, label_of, 0), as a product: an image-sized np.where costs more
    labels = (label_of * reached).astype(np.int32)
    return _merge_touching(labels, count, merge_ratio), count


def _merge_touching(labels: np.ndarray, count: int, ratio: float) -> np.ndarray:
    """Relabel so that components touching along >= ratio * sqrt(smaller area) are one."""
    pairs = []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        touch = (a > 0) & (b > 0) & (a != b)
        lo, hi = np.minimum(a[touch], b[touch]), np.maximum(a[touch], b[touch])
        pairs.append(lo.astype(np.int64) * count + hi)
    keys, contact = np.unique(np.concatenate(pairs), return_counts=True)
    if len(keys) == 0:
        return labels
    area = np.bincount(labels.reshape(-1), minlength=count).astype(np.float64)
    parent = np.arange(count)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    for key, n in zip(keys.tolist(), contact.tolist(), strict=True):
        a, b = divmod(key, count)
        if n >= ratio * math.sqrt(min(area[a], area[b])):
            ra, rb = root(a), root(b)
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([root(i) for i in range(count)])
    return np.take(roots, labels).astype(np.int32)


def find_clusters(
    depth: np.ndarray,
    candidates: np.ndarray,
    rays: np.ndarray,
    params: ClusterParams = ClusterParams(),
    *,
    noise_at_1m: float = 0.0,
    focal: float,
) -> list[Cluster]:
    """The object candidates among the ``candidates`` pixels, largest first.

    depth: (H, W) float32 metres. candidates: (H, W) bool (valid depth, on no surface).
    rays: (H, W, 3) from :func:`vlaskills.perception.support.pixel_rays`.
    noise_at_1m: the depth sigma at 1 m (metres), e.g. a surface's measured noise.
    focal: pixels, the focal length at this resolution.
    """
    import cv2

    h, w = depth.shape
    slope = math.tan(math.radians(params.max_incidence_deg)) / max(focal, 1e-6)
    measured = (depth > 0).reshape(-1)  # filled dropouts join clusters, not their points
    if params.fill_neighbours > 0:
        depth, candidates = _fill_dropouts(
            depth, candidates, params.fill_neighbours, params.jump_m, slope, noise_at_1m
        )
    z = where32(candidates, depth)
    thr = params.jump_m + slope * z + 3 * math.sqrt(2) * noise_at_1m * z * z
    # the step statistic mixes four readings, each an average of three along the
    # edge: its noise sigma is sqrt(5 / 3) sigma(z)
    step = params.jump_m + 4 * math.sqrt(5 / 3) * noise_at_1m * z * z
    edge = _edges(z, thr, step)
    if params.min_edge_px > 1:  # an outline is a line; a few isolated pixels are noise
        _, edge_labels, stats, _ = cv2.connectedComponentsWithStats(
            edge.astype(np.uint8), connectivity=8
        )
        long_enough = stats[:, cv2.CC_STAT_AREA] >= params.min_edge_px
        long_enough[0] = False
        edge = np.take(long_enough, np.asarray(edge_labels, np.int32))
    core = candidates & ~edge
    if params.min_width_m > 0:
        holes = _small_holes(depth > 0, params.max_hole_px)
        labels, count = _open_components(
            core, holes, z, thr, focal, params.min_width_m / 2, params.merge_ratio
        )
    else:
        count, labels = cv2.connectedComponents(core.astype(np.uint8), connectivity=4)
    # the depth gap to each neighbour (and whether the jump rule allows it) does not
    # change between the two passes: measured once
    gaps: list[tuple[np.ndarray, np.ndarray]] | None = None
    for _ in range(2):  # give the edge pixels back, to the closest neighbour in depth
        todo = candidates & (labels == 0)
        if not todo.any():
            break
        if gaps is None:
            gaps = []
            for dy, dx in _SHIFTS:
                gap = np.abs(_shifted(z, dy, dx, 0.0) - z)
                gaps.append((gap, gap <= thr))
        best = np.full((h, w), np.inf, np.float32)
        chosen = np.zeros((h, w), labels.dtype)
        for (dy, dx), (gap, allowed) in zip(_SHIFTS, gaps, strict=True):
            ln = _shifted(labels, dy, dx, 0)
            better = todo & (ln > 0) & allowed & (gap < best)
            best[better] = gap[better]
            chosen[better] = ln[better]
        # np.where(todo & (chosen > 0), chosen, labels): chosen is 0 but where it was set,
        # on todo pixels, whose label is 0
        labels = labels + chosen
    flat = labels.reshape(-1)
    sizes = np.bincount(flat, minlength=count)
    keep = np.flatnonzero(sizes >= params.min_pixels)
    keep = keep[keep > 0]
    if len(keep) == 0:
        return []
    # only the labelled pixels are sorted and back-projected (a few percent of the image)
    labelled = np.flatnonzero(flat)
    order = labelled[np.argsort(flat[labelled], kind="stable")]
    starts = np.concatenate([[0], np.cumsum(sizes[1:])])  # label l starts at starts[l - 1]
    rays_flat = rays.reshape(-1, 3)
    z_flat = z.reshape(-1)
    out = []
    for label in keep[np.argsort(-sizes[keep], kind="stable")]:
        pixels = order[starts[label - 1] : starts[label]]
        seen = pixels[measured[pixels]]
        points = rays_flat[seen].astype(np.float64) * z_flat[seen, None]
        if len(points) < params.min_pixels:
            continue
        k = len(points) // 50  # the 2nd and 98th percentiles, by partition
        part = np.partition(points, (k, len(points) - 1 - k), axis=0)
        extent = part[len(points) - 1 - k] - part[k]
        if not params.min_size_m <= float(extent.max()) <= params.max_size_m:
            continue
        v, u = np.divmod(pixels, w)
        box = (float(u.min()), float(v.min()), float(u.max() + 1), float(v.max() + 1))
        out.append(Cluster(pixels, points, box, extent))
    return out
