"""Typed values that cross layers: camera frames, detections, poses.

Conventions (everywhere in vlaskills):
- images are RGB, HxWx3, uint8;
- boxes are pixels, ``xyxy`` (x1, y1, x2, y2), x to the right, y down;
- depth is metres, HxW float32; 0, NaN and inf mean "no reading";
- 3D points are metres in the camera optical frame (REP-103: x right, y down,
  z forward); quaternions are ``(qx, qy, qz, qw)``.

Every dataclass is frozen and validates on construction, raising ``ValueError``
with an "expected X, got Y" message: a wrong shape is a bug at the caller,
caught where it happens rather than three layers later.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "CameraIntrinsics",
    "Detections",
    "Frame",
    "Pose6D",
    "PoseCentre",
    "TextMatch",
]


def _expect(condition: bool, what: str, expected: str, got: object) -> None:
    if not condition:
        raise ValueError(f"{what}: expected {expected}, got {got}")


def _typed(value: object) -> str:
    """A value and its type for a message, at most 40 characters of it."""
    return f"{value!r:.40} ({type(value).__name__})"


def _describe(array: np.ndarray) -> str:
    return f"{array.dtype} array of shape {array.shape}"


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height``."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            is_number = isinstance(value, numbers.Real) and not isinstance(value, bool)
            _expect(is_number, name, "a number of pixels", _typed(value))
            object.__setattr__(self, name, float(value))
        for name in ("width", "height"):
            value = getattr(self, name)
            is_int = isinstance(value, numbers.Integral) and not isinstance(value, bool)
            _expect(is_int, name, "a positive integer", _typed(value))
            object.__setattr__(self, name, int(value))
        for name in ("fx", "fy"):
            value = getattr(self, name)
            _expect(math.isfinite(value) and value > 0, name, "a positive focal length", value)
        for name in ("cx", "cy"):
            value = getattr(self, name)
            _expect(math.isfinite(value), name, "a finite principal point", value)
        for name in ("width", "height"):
            value = getattr(self, name)
            _expect(isinstance(value, int) and value > 0, name, "a positive integer", value)

    @classmethod
    def from_matrix(cls, k: Any, width: int, height: int) -> CameraIntrinsics:
        """From a 3x3 camera matrix ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
        matrix = np.asarray(k, dtype=np.float64)
        if matrix.shape == (9,):
            matrix = matrix.reshape(3, 3)
        _expect(matrix.shape == (3, 3), "K", "a 3x3 matrix", matrix.shape)
        return cls(
            fx=float(matrix[0, 0]),
            fy=float(matrix[1, 1]),
            cx=float(matrix[0, 2]),
            cy=float(matrix[1, 2]),
            width=int(width),
            height=int(height),
        )

    @classmethod
    def from_camera_info(cls, info: Mapping[str, Any]) -> CameraIntrinsics:
        """From a sensor_msgs/CameraInfo-like mapping with ``k``, ``width``, ``height``."""
        for key in ("k", "width", "height"):
            _expect(key in info, "camera info", f"a '{key}' field", sorted(info))
        return cls.from_matrix(info["k"], int(info["width"]), int(info["height"]))

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K (float64)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> CameraIntrinsics:
        """The same camera for an image resized to ``width`` x ``height``."""
        sx, sy = width / self.width, height / self.height
        return CameraIntrinsics(
            self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy, width, height
        )


@dataclass(frozen=True)
class Frame:
    """One synchronised camera frame.

    rgb: HxWx3 uint8 RGB. depth: HxW float32 metres, or None. intrinsics are
    required whenever depth is used for 3D; their size must match the image.
    stamp_ns: the capture time, integer nanoseconds since the epoch (exact: a ROS
    header stamp is sec + nanosec); 0 when unknown. source: which image this is,
    ``"<origin>:<which>"`` — ``"file:<path as sent>"``, ``"<camera>:<index> (<file or
    topic>)"`` for a replayed directory or bag, ``"ros:<n> (<topic>)"`` on the node
    (see :mod:`vlaskills.sources`); "" when unknown.
    """

    rgb: np.ndarray
    depth: np.ndarray | None = None
    intrinsics: CameraIntrinsics | None = None
    frame_id: str = "camera_color_optical_frame"
    stamp_ns: int = 0
    source: str = ""

    def __post_init__(self) -> None:
        stamp_ns = self.stamp_ns
        is_int = isinstance(stamp_ns, numbers.Integral) and not isinstance(stamp_ns, bool)
        _expect(is_int and stamp_ns >= 0, "stamp_ns", "integer nanoseconds >= 0", _typed(stamp_ns))
        object.__setattr__(self, "stamp_ns", int(stamp_ns))
        _expect(isinstance(self.source, str), "source", "a string", _typed(self.source))
        _expect(isinstance(self.frame_id, str), "frame_id", "a string", _typed(self.frame_id))
        rgb = self.rgb
        _expect(isinstance(rgb, np.ndarray), "rgb", "a numpy array", type(rgb).__name__)
        _expect(
            rgb.ndim == 3 and rgb.shape[2] == 3 and rgb.dtype == np.uint8,
            "rgb",
            "an HxWx3 uint8 array",
            _describe(rgb),
        )
        _expect(rgb.shape[0] > 0 and rgb.shape[1] > 0, "rgb", "a non-empty image", rgb.shape)
        if self.depth is not None:
            depth = self.depth
            _expect(
                isinstance(depth, np.ndarray) and depth.dtype == np.float32,
                "depth",
                "a float32 array in metres",
                _describe(depth) if isinstance(depth, np.ndarray) else type(depth).__name__,
            )
            _expect(
                depth.shape == rgb.shape[:2],
                "depth",
                f"shape {rgb.shape[:2]} (the image's height, width)",
                depth.shape,
            )
        if self.intrinsics is not None:
            k = self.intrinsics
            _expect(
                (k.height, k.width) == rgb.shape[:2],
                "intrinsics",
                f"an image size of {rgb.shape[1]}x{rgb.shape[0]}",
                f"{k.width}x{k.height}",
            )

    @property
    def stamp(self) -> float:
        """The capture time in float seconds since the epoch (``stamp_ns`` is exact)."""
        return self.stamp_ns * 1e-9

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])


@dataclass(frozen=True, eq=False)
class Detections:
    """N detections as parallel arrays (supervision-style).

    xyxy: (N, 4) float32 pixels. scores: (N,) float32 in [0, 1]. labels: N
    strings from the detector's vocabulary. masks: (N, H, W) bool, or None.
    data: per-detection extras, each a length-N tuple (e.g. ``"source"``: the
    detector(s) that saw it); selection and merging keep them aligned.
    """

    xyxy: np.ndarray
    scores: np.ndarray
    labels: tuple[str, ...]
    masks: np.ndarray | None = None
    data: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        xyxy = np.asarray(self.xyxy, dtype=np.float32)
        if xyxy.size == 0:
            xyxy = xyxy.reshape(0, 4)
        object.__setattr__(self, "xyxy", xyxy)
        object.__setattr__(self, "scores", np.asarray(self.scores, dtype=np.float32))
        object.__setattr__(self, "labels", tuple(self.labels))
        n = len(self.labels)
        _expect(self.xyxy.shape == (n, 4), "xyxy", f"shape ({n}, 4)", self.xyxy.shape)
        _expect(self.scores.shape == (n,), "scores", f"shape ({n},)", self.scores.shape)
        if self.masks is not None:
            masks = self.masks
            _expect(
                masks.ndim == 3 and masks.shape[0] == n and masks.dtype == np.bool_,
                "masks",
                f"an ({n}, H, W) bool array",
                _describe(masks),
            )
        data = {key: tuple(values) for key, values in self.data.items()}
        for key, values in data.items():
            _expect(len(values) == n, f"data[{key!r}]", f"{n} values", len(values))
        object.__setattr__(self, "data", data)

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4), np.float32), np.zeros((0,), np.float32), ())

    @classmethod
    def merge(cls, parts: Sequence[Detections]) -> Detections:
        """One set from several (e.g. several detectors, or tiles); masks are dropped.

        A ``data`` key missing from some parts is filled with None there.
        """
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        keys = dict.fromkeys(k for p in parts for k in p.data)
        return cls(
            xyxy=np.concatenate([p.xyxy for p in parts]),
            scores=np.concatenate([p.scores for p in parts]),
            labels=tuple(label for p in parts for label in p.labels),
            data={
                k: tuple(v for p in parts for v in p.data.get(k, (None,) * len(p))) for k in keys
            },
        )

    def __len__(self) -> int:
        return len(self.labels)

    def __getitem__(self, index: Any) -> Detections:
        """Select by integer array, slice or boolean mask; always returns Detections."""
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        idx = np.arange(len(self))[index]
        return Detections(
            xyxy=self.xyxy[idx],
            scores=self.scores[idx],
            labels=tuple(self.labels[i] for i in idx),
            masks=None if self.masks is None else self.masks[idx],
            data={k: tuple(v[i] for i in idx) for k, v in self.data.items()},
        )

    def only(self, labels: Collection[str] | None) -> Detections:
        """The detections whose label is in ``labels`` (all of them for None)."""
        if labels is None:
            return self
        wanted = set(labels)
        return self[np.array([label in wanted for label in self.labels], dtype=bool)]

    def with_masks(self, masks: np.ndarray) -> Detections:
        return Detections(self.xyxy, self.scores, self.labels, masks, self.data)

    def with_data(self, **data: Sequence[Any]) -> Detections:
        """The same detections with extra per-detection fields (length N each)."""
        extra = {key: tuple(values) for key, values in data.items()}
        return Detections(self.xyxy, self.scores, self.labels, self.masks, {**self.data, **extra})


CENTRE_METHODS = ("surface_centroid", "cylinder_axis", "sphere_centre", "box_centre")


@dataclass(frozen=True)
class PoseCentre:
    """Which point of the object a pose's position is, and how well its fit held.

    method: "surface_centroid" (the visible surface's centroid), "cylinder_axis",
    "sphere_centre" or "box_centre" (a fitted solid's centre). surface_centroid:
    metres, the pose's frame, always kept. shape: the solid tried ("" none); source:
    what chose it ("label", "shape_fit" or ""). radius (metres, cylinder and sphere),
    rms (metres, residual of the points on the fitted surface) and share (0..1 of the
    points within tolerance of it) describe the fit; fallback says why a tried fit was
    not used ("" when it was, or when none was tried).
    """

    method: str
    surface_centroid: tuple[float, float, float]
    shape: str = ""
    source: str = ""
    radius: float = 0.0
    rms: float = 0.0
    share: float = 0.0
    fallback: str = ""

    def __post_init__(self) -> None:
        _expect(self.method in CENTRE_METHODS, "method", f"one of {CENTRE_METHODS}", self.method)
        centroid = tuple(float(v) for v in self.surface_centroid)
        _expect(
            len(centroid) == 3 and all(map(math.isfinite, centroid)),
            "surface_centroid",
            "3 finite values in metres",
            centroid,
        )
        object.__setattr__(self, "surface_centroid", centroid)


@dataclass(frozen=True)
class Pose6D:
    """An object pose: position (metres) and orientation (quaternion xyzw) in ``frame_id``.

    The rotation's columns are the object's principal axes (major, middle,
    minor) expressed in the frame; ``extents`` are the object's full sizes
    along those axes in metres. Quality fields say how far to trust it; ``centre``
    which point of the object ``position`` is (localize_pose sets it).
    """

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    frame_id: str
    extents: tuple[float, float, float] = (0.0, 0.0, 0.0)
    valid_depth_fraction: float = 0.0
    points_used: int = 0
    residual: float = 0.0
    quality: Mapping[str, float] = field(default_factory=dict)
    centre: PoseCentre | None = None  # which point ``position`` is (None: not said)

    def __post_init__(self) -> None:
        position = tuple(float(v) for v in self.position)
        orientation = tuple(float(v) for v in self.orientation)
        _expect(
            len(position) == 3 and all(map(math.isfinite, position)),
            "position",
            "3 finite values in metres",
            position,
        )
        _expect(len(orientation) == 4, "orientation", "a quaternion (qx, qy, qz, qw)", orientation)
        norm = math.sqrt(sum(v * v for v in orientation))
        _expect(abs(norm - 1.0) < 1e-3, "orientation", "a unit quaternion", f"norm {norm:.4f}")
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "orientation", orientation)
        object.__setattr__(self, "extents", tuple(float(v) for v in self.extents))


@dataclass(frozen=True)
class TextMatch:
    """How a free-text query was mapped onto a closed-set detector's label.

    method: how the label relates to the query's noun —
    "exact" / "synonym" (the same thing), "hyponym" (the label is a kind of
    what the query names: "animal" → Cat), "hypernym" (the label is more
    general: "motorcycle" → Vehicle; a weak candidate, never the answer on its
    own), "embedding" (similar wording only), "any" (the query says "object").
    similarity is 1.0 for lexical matches, the cosine similarity for embedding
    matches.
    """

    query: str
    label: str
    similarity: float
    method: str
    alternatives: tuple[tuple[str, float], ...] = ()

    @property
    def is_weak(self) -> bool:
        """A more general label: evidence that needs confirmation, never an answer alone."""
        return self.method == "hypernym"


def as_tuple3(values: Sequence[float]) -> tuple[float, float, float]:
    a, b, c = (float(v) for v in values)
    return (a, b, c)
