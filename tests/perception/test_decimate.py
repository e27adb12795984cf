"""The depth a coarse working resolution sees: one robust reading per block
(vlaskills/perception/decimate.py), on small hand-made depth images whose answer is
known reading by reading."""

from __future__ import annotations

import numpy as np
import pytest

from vlaskills.perception.decimate import block_depth, block_intrinsics
from vlaskills.types import CameraIntrinsics


def _blocks(depth: np.ndarray, stride: int = 3) -> np.ndarray:
    return block_depth(depth.astype(np.float32), np.isfinite(depth) & (depth > 0), stride)


def test_an_edge_inside_a_block_keeps_one_side_never_a_mix():
    depth = np.full((3, 3), 2.0)
    depth[:, :1] = 1.0  # a near object's edge through the block: 3 near, 6 far readings
    assert _blocks(depth)[0, 0] == pytest.approx(2.0)
    depth[:, :2] = 1.0  # now 6 near, 3 far
    assert _blocks(depth)[0, 0] == pytest.approx(1.0)


def test_a_flying_pixel_is_outvoted_and_noise_averaged():
    rng = np.random.default_rng(0)
    surface = 1.0 + rng.normal(0, 0.002, (30, 30))
    surface[4, 4] = 1.5  # a reading between the surface and the wall behind it
    out = _blocks(surface)
    assert out[1, 1] == pytest.approx(surface[3:6, 3:6][surface[3:6, 3:6] < 1.2].mean(), abs=1e-6)
    assert np.std(out - 1.0) < 0.6 * np.std(surface[surface < 1.2] - 1.0)


def test_missing_readings_are_left_out_and_an_empty_block_has_none():
    depth = np.zeros((3, 6))
    depth[1, 1] = 0.8  # the first block: one reading; the second: none
    depth[0, 3:] = np.nan
    depth[1:, 3:] = np.inf
    out = _blocks(depth)
    assert out.shape == (1, 2)
    assert out[0, 0] == pytest.approx(0.8) and out[0, 1] == 0.0


def test_a_staircase_from_a_coarser_depth_camera_steps_nearly_evenly():
    # an oblique face, 8 mm per pixel, registered from a half-resolution camera: each
    # reading repeated over 2 x 2 pixels. One reading per 3 x 3 block (or the block's
    # median) steps 32, 16, 32 mm; the block means 21, 27, 21 (a step rule that cut
    # the first keeps the second together)
    ramp = 1.0 + 0.008 * np.arange(36)
    stairs = np.repeat(ramp[::2], 2)[None, :].repeat(6, axis=0)
    steps = np.diff(_blocks(stairs)[0])
    one_reading = np.diff(stairs[1, 1::3])
    assert np.ptp(one_reading) == pytest.approx(0.016, abs=1e-6)
    assert np.ptp(steps) < 0.35 * np.ptp(one_reading), steps
    assert np.mean(steps) == pytest.approx(0.024, abs=0.001)  # the true slope: 24 mm per block


def test_a_partial_block_at_the_border_counts_only_its_readings():
    depth = np.full((4, 4), 1.0)
    depth[3, :] = 2.0  # the last row of blocks holds one row of readings
    out = _blocks(depth)
    assert out.shape == (2, 2)
    assert np.allclose(out[1], 2.0) and np.allclose(out[0], 1.0)


def test_the_intrinsics_look_at_each_block_centre():
    k = CameraIntrinsics(600.0, 600.0, 320.0, 240.0, 640, 480)
    small = block_intrinsics(k, 3, 160, 214)
    # working pixel (i, j) sees the block centred on full pixel (3 j + 1, 3 i + 1)
    for j, i in [(0, 0), (100, 50), (213, 159)]:
        u_full, v_full = 3 * j + 1, 3 * i + 1
        assert (j - small.cx) / small.fx == pytest.approx((u_full - k.cx) / k.fx)
        assert (i - small.cy) / small.fy == pytest.approx((v_full - k.cy) / k.fy)
    assert (small.width, small.height) == (214, 160)
