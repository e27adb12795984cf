"""COCO pieces: RLE identical to pycocotools (fixtures made with it), polygons, boxes."""

import numpy as np
import pytest

from vlaskills.eval.coco import (
    decode_segmentation,
    encode_rle,
    rle_from_string,
    rle_to_string,
    xywh_to_xyxy,
    xyxy_to_xywh,
)


def _small():
    m = np.zeros((6, 8), bool)
    m[1:4, 2:7] = True
    m[5, 0] = m[0, 7] = True
    return m


def _large():
    m = np.zeros((100, 120), bool)
    m[10:90, 5:110] = True
    m[40:60, 50:70] = False
    return m


# pycocotools.mask.encode(np.asfortranarray(mask.astype(np.uint8)))["counts"] for the masks above
PYCOCOTOOLS = [
    (_small, "5172L0000000ON3"),
    (_large, "n?`2d" + "0" * 89 + "^N" + "0" * 79 + "b1" + "0" * 78 + "nn0"),
]


@pytest.mark.parametrize(("make", "counts"), PYCOCOTOOLS)
def test_compressed_rle_matches_pycocotools(make, counts):
    mask = make()
    assert encode_rle(mask)["counts"] == counts
    assert np.array_equal(
        decode_segmentation({"size": list(mask.shape), "counts": counts}, *mask.shape), mask
    )


def test_rle_round_trips_both_forms():
    rng = np.random.default_rng(0)
    for _ in range(30):
        h, w = rng.integers(1, 40, size=2)
        mask = rng.random((h, w)) < rng.random()
        for compressed in (True, False):
            rle = encode_rle(mask, compressed)
            assert np.array_equal(decode_segmentation(rle, h, w), mask)
    runs = [5, 300, 2, 1000, 7, 0, 12]
    assert rle_from_string(rle_to_string(runs)) == runs


def test_polygons_and_boxes():
    mask = decode_segmentation([[10, 10, 30, 10, 30, 20, 10, 20]], 40, 50)
    assert mask[15, 20] and not mask[5, 5] and mask.sum() == pytest.approx(21 * 11, abs=25)
    assert xywh_to_xyxy([10, 20, 30, 40]) == (10, 20, 40, 60)
    assert xyxy_to_xywh((10, 20, 40, 60)) == [10, 20, 30, 40]


def test_mismatched_sizes_are_refused():
    rle = encode_rle(np.ones((4, 4), bool))
    with pytest.raises(ValueError, match="differs"):
        decode_segmentation(rle, 5, 4)
    with pytest.raises(ValueError, match="sum"):
        decode_segmentation({"size": [4, 4], "counts": [3, 4]}, 4, 4)
