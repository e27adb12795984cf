"""Compositing and shading of ray-cast primitives into RGB, exact depth, normals and owners.

Shading is Blinn-Phong under one directional light plus ambient light, in the
camera optical frame: ``rgb = albedo * (ambient + diffuse * max(0, n.l)) +
gloss * max(0, n.h)^shininess``, with sRGB albedos in [0, 1] used directly (no
gamma handling: the colour namer reads the rendered pixels, not the albedo).
No cast shadows, no inter-reflections. A little Gaussian pixel noise makes the
image look like a sensor's rather than a vector drawing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..types import CameraIntrinsics
from .raycast import Primitive, cast, pixel_rays

__all__ = ["Light", "Material", "Rendering", "render"]


@dataclass(frozen=True)
class Material:
    """Surface appearance. albedo: sRGB in [0, 1]; gloss: specular strength in [0, 1]."""

    albedo: tuple[float, float, float]
    gloss: float = 0.0
    shininess: float = 40.0

    @property
    def luminance(self) -> float:
        """Rec. 709 luma of the albedo in [0, 1]: dark surfaces absorb a sensor's IR too."""
        r, g, b = self.albedo
        return 0.2126 * r + 0.7152 * g + 0.0722 * b


@dataclass(frozen=True)
class Light:
    """A directional light. direction: (3,) towards the light, camera optical frame."""

    direction: tuple[float, float, float] = (-0.3, -0.8, -0.5)  # above, left, behind the camera
    ambient: float = 0.4
    diffuse: float = 0.65
    pixel_noise: float = 1.5  # standard deviation of the RGB noise, in 8-bit levels


@dataclass(frozen=True, eq=False)
class Rendering:
    """One rendered view. H x W arrays; "owner" indexes the rendered items, -1 for none.

    depth: float64 metres along the optical axis, 0 where no surface was hit.
    normal: (H, W, 3) unit outward normals, camera frame. luminance and gloss: the
    owner's albedo luma and specular strength. full_pixels[i]: how many pixels item i
    would cover with nothing in front of it (for occlusion fractions).
    """

    rgb: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    owner: np.ndarray
    luminance: np.ndarray
    gloss: np.ndarray
    full_pixels: tuple[int, ...]

    def mask(self, index: int) -> np.ndarray:
        """(H, W) bool: the pixels where item ``index`` is the visible surface."""
        return np.asarray(self.owner == index)

    def occlusion(self, index: int) -> float:
        """Fraction of item ``index``'s silhouette hidden behind other items (0..1)."""
        full = self.full_pixels[index]
        return 0.0 if full == 0 else 1.0 - float(np.count_nonzero(self.owner == index)) / full


def render(
    items: Sequence[tuple[Primitive, Material]],
    intrinsics: CameraIntrinsics,
    light: Light,
    rng: np.random.Generator,
) -> Rendering:
    """Z-buffer ``items`` (nearest surface wins) and shade the result."""
    h, w = intrinsics.height, intrinsics.width
    depth = np.full((h, w), np.inf)
    normal = np.zeros((h, w, 3))
    owner = np.full((h, w), -1, dtype=np.int32)
    full = []
    for index, (primitive, _) in enumerate(items):
        hits = cast(primitive, intrinsics)
        v0, v1, u0, u1 = hits.window
        full.append(int(np.count_nonzero(np.isfinite(hits.depth))))
        closer = hits.depth < depth[v0:v1, u0:u1]
        depth[v0:v1, u0:u1] = np.where(closer, hits.depth, depth[v0:v1, u0:u1])
        normal[v0:v1, u0:u1] = np.where(closer[..., None], hits.normal, normal[v0:v1, u0:u1])
        owner[v0:v1, u0:u1] = np.where(closer, index, owner[v0:v1, u0:u1])
    materials = [m for _, m in items]
    albedo = np.array([m.albedo for m in materials] + [(0.0, 0.0, 0.0)])[owner]
    gloss = np.array([m.gloss for m in materials] + [0.0])[owner]
    shininess = np.array([m.shininess for m in materials] + [1.0])[owner]
    luminance = np.array([m.luminance for m in materials] + [0.0])[owner]
    rgb = _shade(intrinsics, normal, albedo, gloss, shininess, light, owner >= 0)
    rgb = rgb * 255.0 + rng.normal(0.0, light.pixel_noise, rgb.shape)
    return Rendering(
        rgb=np.clip(np.round(rgb), 0, 255).astype(np.uint8),
        depth=np.where(np.isfinite(depth), depth, 0.0),
        normal=normal,
        owner=owner,
        luminance=luminance,
        gloss=gloss,
        full_pixels=tuple(full),
    )


def _shade(
    intrinsics: CameraIntrinsics,
    normal: np.ndarray,
    albedo: np.ndarray,
    gloss: np.ndarray,
    shininess: np.ndarray,
    light: Light,
    lit: np.ndarray,
) -> np.ndarray:
    """(H, W, 3) float colours in [0, ~1] (0 where nothing was hit)."""
    to_light = np.asarray(light.direction, np.float64)
    to_light = to_light / np.linalg.norm(to_light)
    rays = pixel_rays(intrinsics, (0, intrinsics.height, 0, intrinsics.width))
    view = -rays / np.linalg.norm(rays, axis=-1, keepdims=True)  # towards the camera
    halfway = view + to_light
    halfway /= np.linalg.norm(halfway, axis=-1, keepdims=True)
    lambert = np.clip(normal @ to_light, 0.0, None)
    specular = gloss * np.clip(np.einsum("...i,...i->...", normal, halfway), 0.0, None) ** shininess
    colour = albedo * (light.ambient + light.diffuse * lambert)[..., None] + specular[..., None]
    return np.where(lit[..., None], colour, 0.0)
