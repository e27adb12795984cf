"""The precision bench on a real labelled frame: the reference row agrees with itself."""

from pathlib import Path

import numpy as np
import pytest

from vlaskills.bench.precision import VARIANTS, format_table, mask_iou, precision_bench

pytestmark = pytest.mark.model


def test_mask_iou():
    a = np.zeros((4, 4), bool)
    b = a.copy()
    assert mask_iou(a, b) == 1.0  # both empty
    a[:2] = True
    b[1:3] = True
    assert mask_iou(a, b) == pytest.approx(1 / 3)


def test_precision_bench_on_the_cat(model_store, tmp_path):
    (tmp_path / "chelsea").symlink_to(Path("eval/real/chelsea").resolve())
    report = precision_bench(model_store, tmp_path, repeat=1, scenes=1)
    assert list(report) == list(VARIANTS)
    reference = report["fp32 320"]
    assert reference["iou_vs_fp32_median"] == 1.0 and reference["boxes"] == 1
    assert reference["iou_vs_truth_median"] > 0.5  # u2netp on a generated scene's objects
    assert all(0.0 <= row["iou_vs_fp32_min"] <= 1.0 for row in report.values())
    assert "| int8 320 |" in format_table(report)


def test_the_montage_shows_each_variant_of_each_box(model_store, tmp_path):
    from vlaskills.bench.precision import mask_montage

    (tmp_path / "chelsea").symlink_to(Path("eval/real/chelsea").resolve())
    grid = mask_montage(model_store, tmp_path, tile=64, columns=1)
    assert grid.shape == (64, 64 * len(VARIANTS), 3)  # one box, a tile per variant
    tiles = np.split(grid, len(VARIANTS), axis=1)
    assert all((tile[..., 1].astype(int) - tile[..., 0] > 60).any() for tile in tiles)  # tinted
