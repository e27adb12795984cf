import numpy as np

from vlaskills.perception.ssd_anchors import BoxCoder, decode_boxes, ssd_anchors
from vlaskills.perception_plugins.mobilenet_ssd import OIDV4_ANCHORS


def test_oidv4_anchor_layout_matches_the_model_output():
    anchors = ssd_anchors(OIDV4_ANCHORS)
    # 19x19x3 (reduced lowest layer) + 10x10x6 + 5x5x6 + 3x3x6 + 2x2x6 + 1x1x6
    assert anchors.shape == (1917, 4)
    first = anchors[:3]
    np.testing.assert_allclose(first[:, :2], [[0.5 / 19, 0.5 / 19]] * 3, rtol=1e-6)
    np.testing.assert_allclose(first[0, 2:], [0.1, 0.1], rtol=1e-6)  # (0.1, ratio 1)
    np.testing.assert_allclose(first[1, 2:], [0.2 * np.sqrt(2), 0.2 / np.sqrt(2)], rtol=1e-6)
    last = anchors[-6:]  # the 1x1 layer: scale 0.95, interpolated sqrt(0.95 * 1.0)
    np.testing.assert_allclose(last[:, :2], 0.5)
    np.testing.assert_allclose(last[-1, 2:], [np.sqrt(0.95)] * 2, rtol=1e-6)
    # second layer starts after 1083 anchors, at the centre of a 10x10 grid cell
    np.testing.assert_allclose(anchors[1083, :2], [0.05, 0.05], rtol=1e-6)


def test_decode_zero_encoding_returns_the_anchor_box():
    anchors = np.array([[0.5, 0.4, 0.2, 0.1]], np.float32)
    box = decode_boxes(np.zeros((1, 4), np.float32), anchors, BoxCoder())
    np.testing.assert_allclose(box, [[0.4, 0.35, 0.6, 0.45]], rtol=1e-6)


def test_decode_follows_ty_tx_th_tw_with_scales():
    anchors = np.array([[0.5, 0.5, 0.2, 0.2]], np.float32)
    raw = np.array([[1.0, 2.0, 5 * np.log(2), 0.0]], np.float32)  # dy=+0.02, dx=+0.04, h*2
    x1, y1, x2, y2 = decode_boxes(raw, anchors, BoxCoder())[0]
    assert np.isclose((x1 + x2) / 2, 0.54) and np.isclose((y1 + y2) / 2, 0.52)
    assert np.isclose(y2 - y1, 0.4) and np.isclose(x2 - x1, 0.2)
