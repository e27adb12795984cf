"""Depth noise presets: exactness without noise, sigma ~ Z^2, holes where sensors lose depth."""

import numpy as np
import pytest

from vlaskills.eval.noise import NOISE_PRESETS, DepthNoise, apply_noise
from vlaskills.eval.raycast import Primitive
from vlaskills.eval.render import Light, Material, render
from vlaskills.types import CameraIntrinsics

K = CameraIntrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)


def _wall(z: float, albedo=(0.5, 0.5, 0.5), gloss=0.0):
    wall = Primitive("rectangle", (0, 0, z), np.eye(3), (np.inf, np.inf, 0))
    return render([(wall, Material(albedo, gloss))], K, Light(), np.random.default_rng(0))


def test_none_preset_is_exact_and_every_preset_is_deterministic():
    scene = _wall(1.3)
    exact = apply_noise(NOISE_PRESETS["none"], scene, K, np.random.default_rng(1))
    assert exact.dtype == np.float32 and np.allclose(exact, 1.3)
    for preset in NOISE_PRESETS.values():
        a = apply_noise(preset, scene, K, np.random.default_rng(7))
        b = apply_noise(preset, scene, K, np.random.default_rng(7))
        assert np.array_equal(a, b)


@pytest.mark.parametrize("z", [0.5, 1.0, 2.0])
def test_axial_noise_grows_with_the_square_of_depth(z):
    noise = DepthNoise("gauss", sigma_at_1m=0.002)
    depth = apply_noise(noise, _wall(z), K, np.random.default_rng(0))
    assert np.std(depth - z) == pytest.approx(0.002 * z**2, rel=0.02)


def test_disparity_quantisation_steps_grow_with_depth():
    noise = DepthNoise("steps", disparity_step_px=1 / 8, baseline_m=0.05)
    for z in (0.7, 1.4):
        depth = apply_noise(noise, _wall(z), K, np.random.default_rng(0))
        step = z * z * (1 / 8) / (K.fx * 0.05)  # dZ = Z^2 dd / (f b)
        assert abs(float(depth[0, 0]) - z) <= step / 2 + 1e-6


def test_dark_and_glossy_surfaces_lose_readings_and_millimetres_round():
    noise = DepthNoise("holes", dark_dropout=0.8, specular_dropout=1.0, millimetre=True)
    dark = apply_noise(noise, _wall(1.0, albedo=(0.05, 0.05, 0.05)), K, np.random.default_rng(0))
    assert np.mean(dark == 0) == pytest.approx(0.8, abs=0.02)
    # a glossy wall facing the camera mirrors the projector back around the optical axis
    glossy = apply_noise(noise, _wall(1.0, gloss=0.8), K, np.random.default_rng(0))
    assert glossy[240, 320] == 0 and glossy[0, 0] > 0
    assert np.allclose(glossy[glossy > 0] * 1000, np.round(glossy[glossy > 0] * 1000), atol=1e-3)


def test_depth_edges_get_flying_pixels_and_holes():
    near = Primitive("box", (0, 0, 0.8), np.eye(3), (0.2, 0.2, 0.02))
    far = Primitive("rectangle", (0, 0, 1.5), np.eye(3), (np.inf, np.inf, 0))
    scene = render(
        [(near, Material((0.5, 0.5, 0.5))), (far, Material((0.5, 0.5, 0.5)))],
        K,
        Light(),
        np.random.default_rng(0),
    )
    noise = DepthNoise("edges", flying=1.0, edge_band_px=2)
    depth = apply_noise(noise, scene, K, np.random.default_rng(0))
    between = (depth > 0.8) & (depth < 1.49)
    assert 0 < between.sum() < 0.05 * depth.size  # only along the box's outline
    holes = apply_noise(DepthNoise("h", edge_dropout=1.0), scene, K, np.random.default_rng(0))
    # holes fall on both sides of the edge; flying pixels only move the near side's readings
    assert 1.5 * between.sum() < (holes == 0).sum() < 2.5 * between.sum()
