"""Two cups of one shape crossing on a table, rendered frame by frame with exact depth.

A low camera (22 cm above the table) looks along it. Two equal cylinders
(8 cm across, 12 cm tall) slide in opposite directions: the near one (72 cm
ahead) from left to right, the far one (98 cm ahead) from right to left, so
in the middle of the sequence the near cup passes in front of the far one and
hides it completely for a dozen frames. Each frame is ray cast
(:mod:`vlaskills.eval.render`) at 320x240 with its own stamp (10 Hz); the truth
is the renderer's owner image (which object each pixel shows) and the cylinders'
true centres, never the code under test.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from vlaskills.eval.raycast import Primitive
from vlaskills.eval.render import Light, Material, render
from vlaskills.types import CameraIntrinsics, Frame

INTRINSICS = CameraIntrinsics(307.5, 307.5, 159.5, 119.5, 320, 240)
FRAME_ID = "crossing_camera_optical_frame"
START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 100_000_000  # 10 Hz
NEAR, FAR = 0, 1  # object indices (owner values)
RADIUS, HEIGHT = 0.04, 0.12
TRAVEL = 0.4  # metres each cup slides, centred on the camera's axis
_CAMERA_POSITION = np.array([0.0, 0.0, 0.22])
_CAMERA_TARGET = np.array([0.0, 0.9, 0.06])


@dataclass(frozen=True, eq=False)
class CrossingFrame:
    index: int
    frame: Frame  # rgb, float32 depth (metres, 0 = none), intrinsics, stamp, frame id
    owner: np.ndarray  # (H, W) int32: NEAR, FAR, 2+ for the table and wall, -1 none
    centres: tuple[np.ndarray, np.ndarray]  # true cylinder centres, camera optical frame
    world: tuple[np.ndarray, np.ndarray]  # the same in the table's frame (z up, table z = 0)
    occlusion: tuple[float, float]  # hidden share of each cup's silhouette (0..1)


def camera_pose() -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """The camera optical frame's pose in the table's frame: translation (m), xyzw."""
    from vlaskills.perception.geometry import rotation_to_quaternion

    x, y, z = (float(v) for v in _CAMERA_POSITION)
    return (x, y, z), rotation_to_quaternion(_camera_rotation())


def _camera_rotation() -> np.ndarray:
    """Optical axes (x right, y down, z forward) as world columns (world z up)."""
    forward = _CAMERA_TARGET - _CAMERA_POSITION
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return np.column_stack([right, np.cross(forward, right), forward])


def crossing_frames(count: int = 100) -> Iterator[CrossingFrame]:
    """``count`` frames of the crossing, the cups' paths spread over them."""
    rotation = _camera_rotation()

    def in_camera(world: np.ndarray) -> np.ndarray:
        return np.asarray(rotation.T @ (world - _CAMERA_POSITION))

    def primitive(kind: str, centre: np.ndarray, axes: np.ndarray, dims: object) -> Primitive:
        return Primitive(kind, in_camera(centre), rotation.T @ axes, np.asarray(dims, float))

    lie_y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # normal → world y
    cup = (2 * RADIUS, 2 * RADIUS, HEIGHT)
    for k in range(count):
        t = k / max(count - 1, 1)
        near = np.array([-TRAVEL / 2 + TRAVEL * t, 0.72, HEIGHT / 2])
        far = np.array([TRAVEL / 2 - TRAVEL * t, 0.98, HEIGHT / 2])
        items = [
            (primitive("cylinder", near, np.eye(3), cup), Material((0.75, 0.1, 0.1), 0.5)),
            (primitive("cylinder", far, np.eye(3), cup), Material((0.2, 0.6, 0.25), 0.5)),
            (
                primitive("rectangle", np.array([0.0, 1.0, 0.0]), np.eye(3), (2.4, 1.6, 0.0)),
                Material((0.62, 0.45, 0.3)),
            ),
            (
                primitive("rectangle", np.array([0.0, 1.8, 0.5]), lie_y, (4.0, 3.0, 0.0)),
                Material((0.78, 0.78, 0.74)),
            ),
        ]
        rendering = render(items, INTRINSICS, Light(), np.random.default_rng(k))
        frame = Frame(
            rendering.rgb,
            rendering.depth.astype(np.float32),
            INTRINSICS,
            frame_id=FRAME_ID,
            stamp_ns=START_NS + k * PERIOD_NS,
        )
        yield CrossingFrame(
            k,
            frame,
            rendering.owner,
            (in_camera(near), in_camera(far)),
            (near, far),
            (rendering.occlusion(NEAR), rendering.occlusion(FAR)),
        )


def owner_of(owner: np.ndarray, mask: np.ndarray) -> int | None:
    """The cup (NEAR or FAR) that shows on most of ``mask``'s pixels, if most are a cup."""
    values = owner[mask]
    if values.size == 0:
        return None
    counts = [int(np.count_nonzero(values == i)) for i in (NEAR, FAR)]
    best = int(np.argmax(counts))
    return best if counts[best] > values.size / 2 else None
