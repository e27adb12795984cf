"""A rendered RGB-D rig for the registration tests: a colour camera and a depth camera beside it.

A box (16 x 10 x 8 cm, yawed) on a table in front of a wall, seen by a colour camera
(640x480) 50 cm above the table, and by a depth camera at half that resolution
(320x240), 25 mm to the colour camera's left and turned 2 degrees, as on RGB-D
sensors whose depth module sits beside the RGB one. Rendered with the project's
ray-caster (vlaskills.eval.render / raycast), each camera from its own pose and
intrinsics, so the exact depth of the colour pixels (what a registered stream
would deliver) and the depth camera's own image are both truth from the scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vlaskills.eval.raycast import Primitive
from vlaskills.eval.render import Light, Material, render
from vlaskills.types import CameraIntrinsics

__all__ = [
    "BOX_CENTRE_COLOUR",
    "COLOR_K",
    "DEPTH_K",
    "DEPTH_TO_COLOR",
    "RgbdViews",
    "half_resolution",
    "render_views",
    "transform_matrix",
]

COLOR_K = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)


def half_resolution(k: CameraIntrinsics) -> CameraIntrinsics:
    """The intrinsics of the same camera at half the resolution (pixel centres at integers)."""
    return CameraIntrinsics(
        k.fx / 2,
        k.fy / 2,
        (k.cx + 0.5) / 2 - 0.5,
        (k.cy + 0.5) / 2 - 0.5,
        k.width // 2,
        k.height // 2,
    )


DEPTH_K = half_resolution(COLOR_K)


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transform_matrix(rotation: np.ndarray, translation: tuple[float, float, float]) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


# the depth optical frame in the colour optical frame (maps depth coordinates to colour ones)
DEPTH_TO_COLOR = transform_matrix(_rot_y(math.radians(2.0)), (-0.025, 0.002, 0.001))

_EYE = np.array([0.0, 0.0, 0.5])
_TARGET = np.array([0.0, 0.9, 0.0])
_BOX = (np.array([0.05, 0.9, 0.04]), _rot_z(math.radians(20.0)), (0.16, 0.10, 0.08))


def _looking_at(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The world pose (4x4) of an optical frame (x right, y down, z forward) at ``position``."""
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return transform_matrix(np.column_stack([right, np.cross(forward, right), forward]), position)


_COLOUR_IN_WORLD = _looking_at(_EYE, _TARGET)
BOX_CENTRE_COLOUR = tuple(
    float(v) for v in (np.linalg.inv(_COLOUR_IN_WORLD) @ np.append(_BOX[0], 1.0))[:3]
)


def _scene(camera_in_world: np.ndarray) -> list[tuple[Primitive, Material]]:
    world_to_camera = np.linalg.inv(camera_in_world)
    r, t = world_to_camera[:3, :3], world_to_camera[:3, 3]
    lie_y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # normal along y
    world = [
        ("rectangle", np.array([0.0, 1.0, 0.0]), np.eye(3), (2.4, 1.6, 0.0), (0.55, 0.4, 0.25)),
        ("rectangle", np.array([0.0, 1.8, 0.5]), lie_y, (4.0, 3.0, 0.0), (0.8, 0.8, 0.75)),
        ("box", _BOX[0], _BOX[1], _BOX[2], (0.2, 0.35, 0.8)),
    ]
    return [
        (Primitive(kind, r @ centre + t, r @ rot, np.asarray(dims)), Material(albedo))
        for kind, centre, rot, dims, albedo in world
    ]


@dataclass(frozen=True, eq=False)
class RgbdViews:
    """rgb: 480x640x3 uint8. registered: 480x640 float32 metres (the colour camera's exact
    depth). depth: 240x320 float32 metres, from the depth camera's own pose."""

    rgb: np.ndarray
    registered: np.ndarray
    depth: np.ndarray


def render_views(seed: int = 0) -> RgbdViews:
    rng = np.random.default_rng(seed)
    colour = render(_scene(_COLOUR_IN_WORLD), COLOR_K, Light(), rng)
    depth_in_world = _COLOUR_IN_WORLD @ DEPTH_TO_COLOR
    depth = render(_scene(depth_in_world), DEPTH_K, Light(), rng)
    return RgbdViews(colour.rgb, colour.depth.astype(np.float32), depth.depth.astype(np.float32))
