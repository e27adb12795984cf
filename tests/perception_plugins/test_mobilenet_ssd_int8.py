"""mobilenet_ssd precision: int8 (QDQ, made at pull) finds what fp32 finds on real photos."""

import numpy as np
import pytest

from vlaskills.perception.boxes import box_iou, select
from vlaskills.perception_plugins.mobilenet_ssd import MobileNetSSD, MobileNetSSDParams

pytestmark = pytest.mark.model


@pytest.mark.parametrize("photo", ["coffee", "astronaut"])
def test_int8_keeps_the_fp32_detections(model_store, photo, request):
    frame = request.getfixturevalue(photo)
    found = {}
    for precision in ("fp32", "int8"):
        detector = MobileNetSSD(MobileNetSSDParams(precision=precision), model_store)
        found[precision] = select(detector.detect(frame.rgb), 0.3, 0.45, 20)
    fp32, int8 = found["fp32"], found["int8"]
    confident = fp32[fp32.scores >= 0.4]  # a box at the threshold may fall either side
    assert len(confident) > 0
    iou = box_iou(confident.xyxy, int8.xyxy)
    for i, label in enumerate(confident.labels):  # each has an int8 twin: label and box
        # (not its score: the coffee cup's moves by 0.24, one reason int8 is not the default)
        twin = np.array([lab == label for lab in int8.labels], dtype=bool) & (iou[i] >= 0.8)
        assert twin.any(), (label, confident.scores[i])


def test_an_unknown_precision_is_refused():
    with pytest.raises(ValueError, match="expected one of"):
        MobileNetSSDParams(precision="int4")
