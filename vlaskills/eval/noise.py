"""Depth noise models of real RGB-D sensors, applied to exact rendered depth.

Effects, in the order applied (each a visible parameter of :class:`DepthNoise`):

1. axial noise, Gaussian with sigma = ``sigma_at_1m * Z**2`` (metres): stereo and
   structured-light error grows with the square of depth (Khoshelham and Elberink
   2012 measured about 1.4 mm at 1 m for the Kinect; active stereo such as the
   RealSense D435 is about 2-3 mm at 1 m);
2. disparity quantisation: depth is Z = f * b / disparity with the disparity in
   steps of ``disparity_step_px`` pixels, so the depth step grows as Z**2;
3. flying pixels: within ``edge_band_px`` of a depth discontinuity (a jump larger
   than ``edge_jump`` times the depth between neighbours) a share ``flying`` of the
   pixels get a depth between the near and the far surface;
4. holes (reading 0): at depth edges (``edge_dropout``), on dark surfaces that absorb
   the projector's infrared (albedo luma below ``dark_luminance``: ``dark_dropout``),
   on glossy surfaces where the mirror reflection points back at the camera
   (``specular_cos``: ``specular_dropout``), at grazing angles (``grazing_cos``),
   and at random (``random_dropout``);
5. millimetre quantisation, as a 16-bit depth PNG in millimetres stores it.

Deterministic for a given ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..types import CameraIntrinsics
from .raycast import pixel_rays
from .render import Rendering

__all__ = ["NOISE_PRESETS", "DepthNoise", "apply_noise"]


@dataclass(frozen=True)
class DepthNoise:
    """A depth sensor's imperfections; all zero is exact depth (see the module docstring)."""

    name: str
    sigma_at_1m: float = 0.0  # metres of axial noise at 1 m (scales with Z**2)
    disparity_step_px: float = 0.0  # disparity quantum in pixels; 0: none
    baseline_m: float = 0.05  # stereo baseline for the disparity quantisation
    edge_jump: float = 0.03  # a depth edge: neighbours differ by more than this * Z
    edge_band_px: int = 2  # pixels each side of a depth edge that it affects
    flying: float = 0.0  # share of edge-band pixels with a mixed (flying) depth
    edge_dropout: float = 0.0  # probability of a hole in the edge band
    dark_luminance: float = 0.12  # albedo luma below which a surface absorbs the IR
    dark_dropout: float = 0.0  # probability of a hole on a dark surface
    specular_cos: float = 0.97  # cos(mirror direction, view ray) above which a glossy
    specular_dropout: float = 0.0  # surface saturates the sensor: hole probability
    grazing_cos: float = 0.15  # |cos(normal, view ray)| below which readings drop
    grazing_dropout: float = 0.0
    random_dropout: float = 0.0
    millimetre: bool = False  # round to whole millimetres (16-bit PNG storage)


NOISE_PRESETS: dict[str, DepthNoise] = {
    preset.name: preset
    for preset in (
        DepthNoise("none"),
        DepthNoise(
            "low",
            sigma_at_1m=0.001,
            disparity_step_px=1 / 32,
            flying=0.1,
            edge_dropout=0.2,
            dark_dropout=0.2,
            specular_dropout=0.5,
            grazing_dropout=0.3,
            random_dropout=0.001,
            millimetre=True,
        ),
        DepthNoise(
            "realistic",
            sigma_at_1m=0.0025,
            disparity_step_px=1 / 16,
            flying=0.3,
            edge_dropout=0.5,
            dark_dropout=0.5,
            specular_dropout=0.9,
            grazing_dropout=0.7,
            random_dropout=0.005,
            millimetre=True,
        ),
        DepthNoise(
            "heavy",
            sigma_at_1m=0.005,
            disparity_step_px=1 / 8,
            edge_band_px=3,
            flying=0.5,
            edge_dropout=0.7,
            dark_dropout=0.85,
            specular_dropout=1.0,
            grazing_dropout=0.9,
            random_dropout=0.02,
            millimetre=True,
        ),
    )
}


def _edge_band(depth: np.ndarray, jump: float, band: int) -> tuple[np.ndarray, np.ndarray]:
    """(bool band, float64 far depth): pixels near a depth edge and the far side's depth."""
    import cv2

    valid = depth > 0
    far = np.where(valid, depth, 0.0)
    near = np.where(valid, depth, np.inf)
    kernel = np.ones((2 * band + 1, 2 * band + 1), np.uint8)
    far_max = cv2.dilate(far.astype(np.float32), kernel).astype(np.float64)
    near_min = -cv2.dilate(-np.where(np.isinf(near), 1e6, near).astype(np.float32), kernel)
    edge = valid & ((far_max - near_min) > jump * depth)
    return edge, far_max


def apply_noise(
    noise: DepthNoise,
    rendering: Rendering,
    intrinsics: CameraIntrinsics,
    rng: np.random.Generator,
) -> np.ndarray:
    """(H, W) float32 depth in metres with ``noise`` applied; 0 marks a missing reading."""
    exact = rendering.depth
    valid = exact > 0
    depth = exact.copy()
    if noise.sigma_at_1m > 0:
        depth += rng.standard_normal(depth.shape) * noise.sigma_at_1m * exact**2
    if noise.disparity_step_px > 0:
        focal_baseline = intrinsics.fx * noise.baseline_m
        with np.errstate(divide="ignore"):
            disparity = np.where(valid, focal_baseline / np.maximum(depth, 1e-6), 0.0)
        step = noise.disparity_step_px
        quantised = np.maximum(np.round(disparity / step), 1.0) * step
        depth = np.where(valid, focal_baseline / quantised, 0.0)
    holes = np.zeros(depth.shape, dtype=bool)
    if noise.flying > 0 or noise.edge_dropout > 0:
        edge, far = _edge_band(exact, noise.edge_jump, noise.edge_band_px)
        flying = edge & (rng.random(depth.shape) < noise.flying)
        mix = rng.random(depth.shape)
        depth = np.where(flying, depth + mix * (far - depth), depth)
        holes |= edge & (rng.random(depth.shape) < noise.edge_dropout)
    if noise.dark_dropout > 0:
        dark = valid & (rendering.luminance < noise.dark_luminance)
        holes |= dark & (rng.random(depth.shape) < noise.dark_dropout)
    if noise.specular_dropout > 0 or noise.grazing_dropout > 0:
        rays = pixel_rays(intrinsics, (0, intrinsics.height, 0, intrinsics.width))
        view = -rays / np.linalg.norm(rays, axis=-1, keepdims=True)
        cos = np.einsum("...i,...i->...", rendering.normal, view)
        # the mirror direction of the view ray meets the camera when cos(2 theta) is near 1
        mirror = 2 * cos**2 - 1
        glossy = valid & (rendering.gloss > 0.3) & (mirror > noise.specular_cos)
        holes |= glossy & (rng.random(depth.shape) < noise.specular_dropout)
        grazing = valid & (np.abs(cos) < noise.grazing_cos)
        holes |= grazing & (rng.random(depth.shape) < noise.grazing_dropout)
    if noise.random_dropout > 0:
        holes |= rng.random(depth.shape) < noise.random_dropout
    depth = np.where(valid & ~holes, depth, 0.0)
    if noise.millimetre:
        depth = np.round(depth * 1000.0) / 1000.0
    return depth.astype(np.float32)
