"""Static rigid transforms between frames (camera → base), applied to poses."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..types import Pose6D
from .geometry import quaternion_to_rotation, rotation_to_quaternion

__all__ = ["StaticTransform"]


@dataclass(frozen=True)
class StaticTransform:
    """The pose of ``child`` (e.g. the camera optical frame) in ``parent`` (e.g. base_link)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]  # xyzw

    @property
    def matrix(self) -> np.ndarray:
        """4x4 homogeneous transform mapping child coordinates to parent coordinates."""
        out = np.eye(4)
        out[:3, :3] = quaternion_to_rotation(self.rotation)
        out[:3, 3] = self.translation
        return out

    def point(self, p: np.ndarray | tuple[float, ...]) -> np.ndarray:
        return np.asarray(self.matrix[:3, :3] @ np.asarray(p, float) + self.matrix[:3, 3])

    def vector(self, v: np.ndarray | tuple[float, ...]) -> np.ndarray:
        return np.asarray(self.matrix[:3, :3] @ np.asarray(v, float))

    def pose(self, pose: Pose6D) -> Pose6D:
        """``pose`` (in ``child``) expressed in ``parent``."""
        rotation = self.matrix[:3, :3] @ quaternion_to_rotation(pose.orientation)
        position = self.point(pose.position)
        centre = pose.centre
        if centre is not None:  # the kept surface centroid moves with the pose
            surface = self.point(centre.surface_centroid)
            centre = replace(centre, surface_centroid=(surface[0], surface[1], surface[2]))
        return replace(
            pose,
            position=(float(position[0]), float(position[1]), float(position[2])),
            orientation=rotation_to_quaternion(rotation),
            frame_id=self.parent,
            centre=centre,
        )

    def inverse(self) -> StaticTransform:
        r = self.matrix[:3, :3].T
        t = -r @ np.asarray(self.translation, float)
        q = rotation_to_quaternion(r)
        return StaticTransform(self.child, self.parent, (float(t[0]), float(t[1]), float(t[2])), q)
