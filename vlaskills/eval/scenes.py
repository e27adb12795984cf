"""Deterministic tabletop and shelf scenes with exact ground truth.

A scene is drawn from a seed: a camera looking at a table (or a shelf unit), and
household objects resting on it in known 6D poses: cups and bottles (cylinders),
boxes, and apples (spheres), in basic colours the colour namer
(:mod:`vlaskills.perception_plugins.color`) names correctly under this lighting
(checked per object: a colour the namer does not confirm is not labelled).
The scene is ray cast once (:mod:`.render`) and then degraded by each requested
depth-noise preset (:mod:`.noise`), giving one :class:`EvalFrame` per preset with
the same RGB, masks, poses and queries.

World frame: z up, the support surface at z = 0, metres. Everything in the frames
is in the camera optical frame (REP-103). Clutter sets how many objects share the
table and how close they stand; at "high" clutter half of the objects are placed
behind one already standing, as seen from the camera, so they are partly hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..perception.geometry import rotation_to_quaternion
from ..perception_plugins.color import ColorVerifierParams, colour_shares, surface_pixels
from ..types import CameraIntrinsics, Frame
from .cases import Category, EvalFrame, ObjectTruth, PoseTruth
from .noise import NOISE_PRESETS, apply_noise
from .queries import generate_queries
from .raycast import Primitive, pixel_rays
from .render import Light, Material, Rendering, render

__all__ = [
    "CATEGORIES",
    "CLUTTER",
    "INTRINSICS",
    "LAYOUTS",
    "PALETTE",
    "SceneSpec",
    "frame_name",
    "generate_scene",
]

# a 640x480 RGB-D camera with a RealSense-D435-like colour focal length
INTRINSICS = CameraIntrinsics(615.0, 615.0, 319.5, 239.5, 640, 480)
LAYOUTS = ("tabletop", "shelf")
# sRGB albedos the colour namer names as intended on shaded cylinders, boxes and
# spheres (tests/eval/test_scenes.py). Not used: white and orange, which the namer
# calls gray and brown where shading darkens them, and sRGB primary blue, which it
# calls purple (Lab hue 306 degrees).
PALETTE: dict[str, tuple[float, float, float]] = {
    "red": (0.75, 0.1, 0.1),
    "green": (0.2, 0.6, 0.25),
    "blue": (0.1, 0.4, 0.85),
    "yellow": (0.92, 0.82, 0.15),
    "black": (0.07, 0.07, 0.07),
    "purple": (0.5, 0.22, 0.65),
    "pink": (1.0, 0.5, 0.85),
    "gray": (0.5, 0.5, 0.5),
    "brown": (0.45, 0.28, 0.12),
}
CATEGORIES = (
    Category("cup"),
    Category("bottle"),
    Category("box"),
    Category("apple"),
)
# objects per scene and the gap between footprints (metres) per clutter level
CLUTTER: dict[str, tuple[tuple[int, int], float]] = {
    "low": ((3, 4), 0.05),
    "medium": ((5, 6), 0.02),
    "high": ((7, 9), 0.0),
}
MIN_VISIBLE_PX = 50  # objects showing fewer pixels are not annotated
COLOUR_CONFIRM_SHARE = 0.5  # the namer must give the intended colour this share of pixels
_WOOD = Material((0.62, 0.45, 0.3))
_WALL = Material((0.78, 0.78, 0.74))
_FLOOR = Material((0.35, 0.33, 0.3))
_SHELF = Material((0.55, 0.55, 0.58), gloss=0.1)


@dataclass(frozen=True)
class SceneSpec:
    """What to generate: layout, seed, clutter level, noise presets and query budget."""

    layout: str = "tabletop"
    seed: int = 0
    clutter: str = "medium"
    noise: tuple[str, ...] = ("none", "low", "realistic", "heavy")
    queries: int = 12

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout: expected one of {LAYOUTS}, got {self.layout!r}")
        if self.clutter not in CLUTTER:
            raise ValueError(f"clutter: expected one of {tuple(CLUTTER)}, got {self.clutter!r}")
        unknown = [n for n in self.noise if n not in NOISE_PRESETS]
        if unknown:
            raise ValueError(f"noise: unknown presets {unknown}; known: {tuple(NOISE_PRESETS)}")


@dataclass(frozen=True, eq=False)
class _Placed:
    """An object in the world: its primitive's world pose, label and colour."""

    label: str
    shape: str
    centre: np.ndarray  # (3,) world
    rotation: np.ndarray  # (3, 3) local axes in the world
    dimensions: np.ndarray  # (3,) full sizes
    colour: str
    gloss: float


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_LIE_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # local z → world x
_LIE_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # local z → world y


def _draw_object(rng: np.random.Generator, colours: list[str], max_height: float) -> _Placed:
    """An object resting at the world origin (not yet placed), with a random yaw."""
    label = str(rng.choice(["cup", "bottle", "box", "apple"], p=[0.32, 0.24, 0.26, 0.18]))
    yaw = _rot_z(float(rng.uniform(0, 2 * math.pi)))
    if label == "apple":
        colour = str(rng.choice([c for c in colours if c in ("red", "green", "yellow")] or ["red"]))
        r = rng.uniform(0.035, 0.045)
        dims, tilt, gloss, shape = np.full(3, 2 * r), np.eye(3), 0.3, "sphere"
    else:
        colour = str(rng.choice(colours))
        if label in ("cup", "bottle"):
            r = rng.uniform(0.035, 0.045) if label == "cup" else rng.uniform(0.03, 0.04)
            h = rng.uniform(0.08, 0.11) if label == "cup" else rng.uniform(0.2, 0.27)
            dims, shape = np.array([2 * r, 2 * r, min(h, max_height)]), "cylinder"
            lying = label == "bottle" and rng.random() < 0.2
            tilt, gloss = (_LIE_X if lying else np.eye(3)), (0.5 if label == "cup" else 0.7)
        else:
            edges = np.sort(rng.uniform([0.1, 0.06, 0.03], [0.2, 0.12, 0.08]))[::-1]
            pick = rng.random()
            # local z is the vertical edge: flat (shortest up), on its side, or standing
            up = 2 if pick < 0.6 else (1 if pick < 0.8 else 0)
            if edges[up] > max_height:
                up = 2
            order = [i for i in range(3) if i != up] + [up]
            dims, tilt, gloss, shape = edges[order], np.eye(3), 0.1, "box"
    rotation = yaw @ tilt
    half_up = 0.5 * float(np.abs(rotation[2]) @ dims)  # vertical half extent
    return _Placed(label, shape, np.array([0.0, 0.0, half_up]), rotation, dims, colour, gloss)


def _footprint(obj: _Placed) -> float:
    """Radius (metres) of a circle around the object's footprint on the support."""
    if obj.shape == "sphere":
        return float(obj.dimensions[0] / 2)
    horizontal = np.abs(obj.rotation[:2]) @ obj.dimensions  # axis-aligned footprint sizes
    if obj.shape == "cylinder" and abs(obj.rotation[2, 2]) > 0.5:
        return float(obj.dimensions[0] / 2)
    return float(np.hypot(*horizontal) / 2)


@dataclass(frozen=True)
class _Camera:
    position: np.ndarray  # world
    rotation: np.ndarray  # optical axes (x right, y down, z forward) as world columns

    @classmethod
    def looking_at(cls, position: np.ndarray, target: np.ndarray) -> _Camera:
        forward = (target - position) / np.linalg.norm(target - position)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        return cls(position, np.column_stack([right, np.cross(forward, right), forward]))

    def point(self, world: np.ndarray) -> np.ndarray:
        return np.asarray(self.rotation.T @ (world - self.position))

    def primitive(self, kind: str, centre: np.ndarray, rot: np.ndarray, dims: object) -> Primitive:
        return Primitive(kind, self.point(centre), self.rotation.T @ rot, np.asarray(dims))


def _in_view(camera: _Camera, obj: _Placed, margin_px: float = 5.0) -> bool:
    """The whole object projects inside the image and its centre is 0.5-1.5 m away."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = obj.centre + (signs * obj.dimensions / 2) @ obj.rotation.T
    p = np.array([camera.point(c) for c in corners])
    if np.any(p[:, 2] <= 0.1):
        return False
    k = INTRINSICS
    u, v = k.fx * p[:, 0] / p[:, 2] + k.cx, k.fy * p[:, 1] / p[:, 2] + k.cy
    inside = (u.min() >= margin_px and u.max() <= k.width - margin_px) and (
        v.min() >= margin_px and v.max() <= k.height - margin_px
    )
    return bool(inside) and 0.5 <= float(np.linalg.norm(camera.point(obj.centre))) <= 1.5


def _tabletop(rng: np.random.Generator, spec: SceneSpec) -> tuple[_Camera, list, list[_Placed]]:
    height = rng.uniform(0.35, 0.65)
    camera = _Camera.looking_at(
        np.array([0.0, 0.0, height]), np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.7, 1.0), 0])
    )
    stuff = [
        ("rectangle", np.array([0.0, 1.0, 0.0]), np.eye(3), (2.4, 1.6, 0.0), _WOOD),
        ("rectangle", np.array([0.0, 1.8, 0.5]), _LIE_Y, (4.0, 3.0, 0.0), _WALL),
    ]
    width = 0.35 if spec.clutter == "high" else 0.6
    regions = [(np.array([-width, 0.3]), np.array([width, 1.6]), 0.0, 0.3)]
    return camera, stuff, _place(rng, spec, camera, regions)


def _shelf(rng: np.random.Generator, spec: SceneSpec) -> tuple[_Camera, list, list[_Placed]]:
    boards = (0.0, 0.4, 0.8)
    front, depth, width = 1.0, 0.35, 1.2
    stuff = [
        ("rectangle", np.array([0.0, front + depth, 0.6]), _LIE_Y, (1.3, 1.8, 0.0), _WALL),
        ("rectangle", np.array([0.0, 1.0, -0.3]), np.eye(3), (4.0, 4.0, 0.0), _FLOOR),
    ]
    for z in boards:
        centre = np.array([0.0, front + depth / 2, z - 0.01])
        stuff.append(("box", centre, np.eye(3), (width, depth, 0.02), _SHELF))
    for x in (-width / 2 - 0.01, width / 2 + 0.01):
        stuff.append(
            ("box", np.array([x, front + depth / 2, 0.5]), np.eye(3), (0.02, depth, 1.2), _SHELF)
        )
    eye = np.array([rng.uniform(-0.15, 0.15), rng.uniform(0.0, 0.45), rng.uniform(0.45, 0.75)])
    camera = _Camera.looking_at(eye, np.array([eye[0] * 0.5, front + 0.15, eye[2] - 0.3]))
    regions = [
        (
            np.array([-width / 2 + 0.05, front + 0.04]),
            np.array([width / 2 - 0.05, front + depth - 0.04]),
            z,
            0.37,
        )
        for z in boards
    ]
    return camera, stuff, _place(rng, spec, camera, regions)


def _place(
    rng: np.random.Generator,
    spec: SceneSpec,
    camera: _Camera,
    regions: list[tuple[np.ndarray, np.ndarray, float, float]],
) -> list[_Placed]:
    """Rejection-sample resting objects inside ``regions`` (xy low, xy high, z, max height)."""
    (low_n, high_n), gap = CLUTTER[spec.clutter]
    count = int(rng.integers(low_n, high_n + 1))
    colours = [str(c) for c in rng.choice(list(PALETTE), size=4, replace=False)]
    placed: list[_Placed] = []
    for _ in range(count * 60):
        if len(placed) == count:
            break
        low, high, z, max_height = regions[int(rng.integers(len(regions)))]
        obj = _draw_object(rng, colours, max_height)
        xy = rng.uniform(low, high)
        if spec.clutter == "high" and placed and rng.random() < 0.5:
            # behind an object already placed, as seen from the camera: occlusion
            front = placed[int(rng.integers(len(placed)))].centre[:2]
            away = front - camera.position[:2]
            away /= np.linalg.norm(away)
            side = np.array([-away[1], away[0]])
            xy = front + away * rng.uniform(0.1, 0.25) + side * rng.uniform(-0.06, 0.06)
        centre = obj.centre + np.array([xy[0], xy[1], z])
        radius = _footprint(obj)
        clear = all(
            np.hypot(*(centre[:2] - other.centre[:2])) > radius + _footprint(other) + gap
            for other in placed
        )
        candidate = _Placed(
            obj.label, obj.shape, centre, obj.rotation, obj.dimensions, obj.colour, obj.gloss
        )
        if clear and _in_view(camera, candidate):
            placed.append(candidate)
    return placed


def _confirmed_colour(rendering: Rendering, index: int, intended: str) -> str | None:
    """The intended colour if the colour namer agrees on the visible surface, else None."""
    mask = rendering.mask(index)
    params = ColorVerifierParams()
    shares = colour_shares(surface_pixels(rendering.rgb, mask, params.surface_band), params)
    top = max(shares, key=lambda name: shares[name])
    return intended if top == intended and shares[intended] >= COLOUR_CONFIRM_SHARE else None


def _truths(rendering: Rendering, camera: _Camera, placed: list[_Placed]) -> list[ObjectTruth]:
    rays = pixel_rays(INTRINSICS, (0, INTRINSICS.height, 0, INTRINSICS.width))
    truths = []
    for index, obj in enumerate(placed):
        mask = rendering.mask(index)
        if np.count_nonzero(mask) < MIN_VISIBLE_PX:
            continue
        v, u = np.nonzero(mask)
        points = rays[v, u] * rendering.depth[v, u][:, None]
        visible = tuple(float(c) for c in points.mean(axis=0))
        centre = camera.point(obj.centre)
        pose = PoseTruth(
            shape=obj.shape,
            position=(float(centre[0]), float(centre[1]), float(centre[2])),
            orientation=rotation_to_quaternion(camera.rotation.T @ obj.rotation),
            dimensions=(
                float(obj.dimensions[0]),
                float(obj.dimensions[1]),
                float(obj.dimensions[2]),
            ),
            visible_centroid=(visible[0], visible[1], visible[2]),
        )
        truths.append(
            ObjectTruth(
                id=index + 1,
                label=obj.label,
                bbox=(float(u.min()), float(v.min()), float(u.max() + 1), float(v.max() + 1)),
                mask=mask,
                colour=_confirmed_colour(rendering, index, obj.colour),
                pose=pose,
                occlusion=round(rendering.occlusion(index), 4),
            )
        )
    return truths


def frame_name(spec: SceneSpec, noise: str) -> str:
    """The name of the frame of ``spec`` under noise preset ``noise``."""
    return f"{spec.layout}-{spec.seed:04d}-{noise}"


def generate_scene(spec: SceneSpec) -> list[EvalFrame]:
    """One EvalFrame per noise preset of ``spec`` (same scene, same seed → same frames)."""
    rng = np.random.default_rng([spec.seed, LAYOUTS.index(spec.layout)])
    build = _tabletop if spec.layout == "tabletop" else _shelf
    camera, stuff, placed = build(rng, spec)
    items = [
        (
            camera.primitive(o.shape, o.centre, o.rotation, o.dimensions),
            Material(PALETTE[o.colour], o.gloss),
        )
        for o in placed
    ]
    items += [(camera.primitive(kind, c, r, d), m) for kind, c, r, d, m in stuff]
    rendering = render(items, INTRINSICS, Light(), rng)
    objects = tuple(_truths(rendering, camera, placed))
    up = camera.rotation.T @ np.array([0.0, 0.0, 1.0])  # the table's normal, camera frame
    queries = tuple(generate_queries(objects, CATEGORIES, rng, spec.queries, up))
    # the robot knows where its camera is: grasps then know which way is up
    qx, qy, qz, qw = rotation_to_quaternion(camera.rotation)
    extrinsics = (
        "frames.base_frame=table",
        "frames.camera_translation=[{:.6f}, {:.6f}, {:.6f}]".format(*camera.position),
        f"frames.camera_rotation=[{qx:.8f}, {qy:.8f}, {qz:.8f}, {qw:.8f}]",
    )
    frames = []
    for noise_index, noise_name in enumerate(spec.noise):
        noise = NOISE_PRESETS[noise_name]
        depth_rng = np.random.default_rng(
            [spec.seed, LAYOUTS.index(spec.layout), 1000 + noise_index]
        )
        depth = apply_noise(noise, rendering, INTRINSICS, depth_rng)
        frames.append(
            EvalFrame(
                name=frame_name(spec, noise_name),
                frame=Frame(rendering.rgb, depth, INTRINSICS),
                objects=objects,
                queries=queries,
                categories=CATEGORIES,
                feed=frozenset({"boxes", "masks"}),
                overrides=extrinsics,
                tags={
                    "source": "generated",
                    "layout": spec.layout,
                    "seed": spec.seed,
                    "clutter": spec.clutter,
                    "noise": noise_name,
                    "sigma_at_1m_mm": noise.sigma_at_1m * 1000,
                },
            )
        )
    return frames
