"""The default detector on real photos: boxes must land on the objects."""

import numpy as np
import pytest

from vlaskills.failures import BackendError, ModelMissingError
from vlaskills.models import ModelStore
from vlaskills.perception.boxes import box_iou, select
from vlaskills.perception_plugins.mobilenet_ssd import (
    MobileNetSSD,
    MobileNetSSDParams,
    decode_caffe_ssd,
)
from vlaskills.timing import Timings

# Hand-labelled on scikit-image's photos (xyxy pixels)
COFFEE_CUP = [178, 18, 418, 305]  # the cup from rim to handle, without the saucer
ASTRONAUT = [15, 15, 365, 512]  # Eileen Collins in her suit, hair to the bottom edge
CAT = [0, 0, 440, 300]  # Chelsea fills most of the frame


@pytest.fixture(scope="module")
def detector(model_store: ModelStore) -> MobileNetSSD:
    ssd = MobileNetSSD(MobileNetSSDParams(), model_store)
    ssd.load()
    return ssd


@pytest.mark.model
@pytest.mark.parametrize(
    ("image", "label", "truth"),
    [
        ("coffee", "Coffee cup", COFFEE_CUP),
        ("astronaut", "Person", ASTRONAUT),
        ("chelsea", "Cat", CAT),
    ],
)
def test_top_detection_lands_on_the_labelled_object(detector, image, label, truth):
    from skimage import data

    rgb = getattr(data, image)()
    timings = Timings()
    dets = select(detector.detect(rgb, timings=timings), 0.35, 0.45, 10)
    assert dets.labels[0] == label
    assert box_iou(dets.xyxy[:1], np.array([truth]))[0, 0] >= 0.5
    assert set(timings.ms) == {"preprocess", "model", "decode"}


@pytest.mark.model
def test_prompts_restrict_a_closed_vocabulary(detector, coffee):
    only_people = detector.detect(coffee.rgb, prompts=["Person"])
    assert set(only_people.labels) <= {"Person"}
    assert "Coffee cup" in detector.detect(coffee.rgb).labels


@pytest.mark.model
def test_vocabulary_is_known_before_loading(model_store):
    ssd = MobileNetSSD(MobileNetSSDParams(), model_store)
    assert ssd.vocabulary is not None and "Mug" in ssd.vocabulary and len(ssd.vocabulary) == 23


def test_caffe_model_files_missing_is_a_clear_error(tmp_path):
    params = MobileNetSSDParams(
        prototxt=str(tmp_path / "x.prototxt"), caffemodel=str(tmp_path / "x.caffemodel")
    )
    ssd = MobileNetSSD(params, ModelStore(tmp_path))
    assert ssd.vocabulary is not None and "person" in ssd.vocabulary
    with pytest.raises(ModelMissingError, match="does not exist"):
        ssd.load()


def test_caffe_garbage_files_fail_as_backend_error(tmp_path):
    proto, weights = tmp_path / "m.prototxt", tmp_path / "m.caffemodel"
    proto.write_text("this is not a prototxt {")
    weights.write_bytes(b"\x00\x01garbage")
    ssd = MobileNetSSD(
        MobileNetSSDParams(prototxt=str(proto), caffemodel=str(weights)), ModelStore(tmp_path)
    )
    with pytest.raises(BackendError, match="Caffe"):
        ssd.load()


def test_caffe_detection_output_decoding():
    rows = np.array(
        [
            [0, 15, 0.9, 0.1, 0.2, 0.5, 0.8],  # person
            [0, 5, 0.05, 0, 0, 1, 1],  # bottle below the floor
            [0, 0, 0.99, 0, 0, 1, 1],
        ],  # background class
        np.float32,
    ).reshape(1, 1, 3, 7)
    dets = decode_caffe_ssd(rows, 200, 100, 0.1)
    assert dets.labels == ("person",)
    np.testing.assert_allclose(dets.xyxy[0], [20, 20, 100, 80], rtol=1e-6)


def test_missing_model_names_the_fix(tmp_path):
    ssd = MobileNetSSD(MobileNetSSDParams(), ModelStore(tmp_path))
    with pytest.raises(ModelMissingError) as info:
        ssd.load()
    assert info.value.hints[0].args == {"command": "vlaskills models pull ssd_mobilenetv2_oidv4"}
