"""base_transform: the one way a skill gives anything in the base frame, fixed or through TF."""

from __future__ import annotations

import numpy as np
import pytest

from vlaskills.config import load_config
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.perception.tf_buffer import TfBuffer
from vlaskills.perception.transforms import StaticTransform
from vlaskills.runtime import Perception
from vlaskills.skills.localize_pose import base_transform
from vlaskills.types import Frame

S = 1_000_000_000
RGB = np.zeros((4, 4, 3), np.uint8)


@pytest.fixture(scope="module")
def config():
    return load_config(None, ["frames.base_frame=base_link", "frames.tf_wait=0.0"])


def test_without_a_base_frame_nothing_is_given_in_it():
    assert base_transform(Perception(load_config(None)), Frame(RGB)) is None


def test_the_fixed_transform_of_the_config(config):
    moved = load_config(
        None, ["frames.base_frame=base_link", "frames.camera_translation=[1, 2, 3]"]
    )
    found = base_transform(Perception(moved), Frame(RGB, frame_id="cam", stamp_ns=5))
    assert isinstance(found, StaticTransform)
    assert (found.parent, found.child, found.translation) == ("base_link", "cam", (1.0, 2.0, 3.0))


def test_through_tf_the_camera_is_looked_up_at_the_images_stamp(config):
    tf = TfBuffer()
    tf.set_transform("base_link", "cam", (0.0, 0.0, 0.0), (0, 0, 0, 1), 10 * S)
    tf.set_transform("base_link", "cam", (1.0, 0.0, 0.0), (0, 0, 0, 1), 11 * S)
    perception = Perception(config, transforms=tf)
    assert perception.derive(config).transforms is tf  # a per-call runtime keeps it
    found = base_transform(perception, Frame(RGB, frame_id="cam", stamp_ns=10 * S + S // 4))
    assert isinstance(found, StaticTransform) and found.translation[0] == pytest.approx(0.25)
    failed = base_transform(perception, Frame(RGB, frame_id="cam", stamp_ns=12 * S, source="x"))
    assert isinstance(failed, SkillFailure) and failed.code is FailureCode.TF_UNAVAILABLE
    assert failed.evidence["reason"] == "too_new" and failed.evidence["frame"]["source"] == "x"
    assert failed.evidence["available_ns"] == [10 * S, 11 * S]
