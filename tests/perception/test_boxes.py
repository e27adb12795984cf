import numpy as np
import pytest

from vlaskills.perception.boxes import box_iou, nms, select
from vlaskills.perception.masks import box_masks, mask_area, mask_centroid
from vlaskills.types import Detections


@pytest.mark.parametrize(
    ("a", "b", "iou"),
    [
        ([0, 0, 10, 10], [0, 0, 10, 10], 1.0),
        ([0, 0, 10, 10], [5, 0, 15, 10], 50 / 150),
        ([0, 0, 10, 10], [10, 10, 20, 20], 0.0),
        ([0, 0, 10, 10], [2, 2, 4, 4], 4 / 100),
        ([0, 0, 0, 0], [0, 0, 0, 0], 0.0),  # degenerate boxes do not divide by zero
    ],
)
def test_box_iou_table(a, b, iou):
    assert box_iou(np.array([a]), np.array([b]))[0, 0] == pytest.approx(iou)


def test_nms_keeps_best_per_cluster_and_is_class_aware():
    xyxy = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [50, 50, 60, 60], [0, 0, 10, 10]], np.float32)
    scores = np.array([0.6, 0.9, 0.5, 0.8], np.float32)
    assert nms(xyxy, scores, 0.5).tolist() == [1, 2]
    classes = np.array([0, 0, 0, 1])
    assert nms(xyxy, scores, 0.5, classes).tolist() == [1, 3, 2]
    assert nms(np.zeros((0, 4)), np.zeros(0), 0.5).size == 0


def test_nms_matches_brute_force_on_random_boxes():
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 100, (200, 2))
    xyxy = np.hstack([xy, xy + rng.uniform(5, 40, (200, 2))]).astype(np.float32)
    scores = rng.uniform(0, 1, 200).astype(np.float32)
    kept = nms(xyxy, scores, 0.4)
    # every pair of kept boxes overlaps at most the threshold; every dropped box
    # overlaps a better kept one by more than it
    iou = box_iou(xyxy, xyxy)
    assert (iou[np.ix_(kept, kept)] - np.eye(len(kept)) <= 0.4 + 1e-6).all()
    for i in set(range(200)) - set(kept.tolist()):
        assert any(iou[i, k] > 0.4 and scores[k] >= scores[i] for k in kept)


def test_select_thresholds_then_nms_then_caps():
    dets = Detections(
        np.array([[0, 0, 10, 10], [1, 1, 10, 10], [20, 20, 30, 30], [40, 40, 50, 50]]),
        np.array([0.9, 0.8, 0.1, 0.7]),
        ("cup", "cup", "cup", "box"),
    )
    out = select(dets, 0.3, 0.5, 1)
    assert out.labels == ("cup",) and out.scores[0] == pytest.approx(0.9)
    assert select(dets, 0.3, 0.5, 10).labels == ("cup", "box")


def test_masks_area_centroid_and_box_masks():
    masks = box_masks(np.array([[1, 2, 4, 3]]), 5, 6)
    assert masks.shape == (1, 5, 6) and mask_area(masks[0]) == 3
    assert mask_centroid(masks[0]) == (2.0, 2.0)
    assert mask_centroid(np.zeros((3, 3), bool)) is None


def test_the_centroid_is_the_mean_of_the_mask_pixels_exactly():
    rng = np.random.default_rng(4)
    for _ in range(200):
        h, w = rng.integers(1, 300, 2)
        mask = rng.random((h, w)) < rng.random() * 0.5
        v, u = np.nonzero(mask)
        want = (float(u.mean()), float(v.mean())) if len(u) else None
        assert mask_centroid(mask) == want  # bit for bit: integer sums, one division
