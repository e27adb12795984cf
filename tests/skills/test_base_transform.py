"""base_transform: the one way a skill gives anything in the base frame, fixed or through TF."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vlaskills.config import load_config
from vlaskills.eval.raycast import Primitive
from vlaskills.eval.render import Light, Material, render
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.perception.geometry import rotation_to_quaternion
from vlaskills.perception.tf_buffer import TfBuffer
from vlaskills.perception.transforms import StaticTransform
from vlaskills.runtime import Perception
from vlaskills.serving.server import SkillServer
from vlaskills.skills.localize_pose import base_transform
from vlaskills.skills.registry import GraspPlan
from vlaskills.types import CameraIntrinsics, Frame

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


# --- a grasp on a rendered box: grasp_in_base uses the camera's transform at the stamp ---
K = CameraIntrinsics(307.5, 307.5, 159.5, 119.5, 320, 240)
_PITCH = np.radians(35.0)
OPTICAL_IN_BASE = np.array(  # optical axes in base_link: 0.6 m up, pitched 35 deg down, along +x
    [
        [0.0, -np.sin(_PITCH), np.cos(_PITCH)],
        [-1.0, 0.0, 0.0],
        [0.0, -np.cos(_PITCH), -np.sin(_PITCH)],
    ]
)
CAMERA = np.array([0.0, 0.0, 0.6])


def _rendered_box() -> Frame:
    rc, p = OPTICAL_IN_BASE, CAMERA

    def placed(kind, centre, rotation, size):
        return Primitive(kind, rc.T @ (np.asarray(centre) - p), rc.T @ rotation, np.asarray(size))

    box = placed("box", (0.85, 0.0, 0.03), np.eye(3), (0.10, 0.05, 0.06))
    table = placed("rectangle", (1.0, 0.0, 0.0), np.eye(3), (2.4, 1.6, 0.0))
    items = [(box, Material((0.1, 0.4, 0.85))), (table, Material((0.6, 0.45, 0.3)))]
    r = render(items, K, Light(), np.random.default_rng(0))
    return Frame(r.rgb, r.depth.astype(np.float32), K, "cam", 10 * S + S // 2, "rendered")


def test_a_grasp_in_base_is_carried_by_the_transform_at_the_images_stamp(model_store):
    config = load_config(
        None,
        [
            "frames.base_frame=base_link",
            "frames.tf_wait=0.0",
            "detector.backend=depth_objects",
            "segmenter.backend=depth",
            "zoom.enabled=false",
        ],
    )
    tf = TfBuffer()
    rotation = rotation_to_quaternion(OPTICAL_IN_BASE)
    # the camera slides 0.2 m sideways between the two samples: at the image's stamp,
    # half-way, it is 0.1 m along +y of where the first sample has it
    tf.set_transform("base_link", "cam", CAMERA, rotation, 10 * S)
    tf.set_transform("base_link", "cam", CAMERA + np.array([0.0, 0.2, 0.0]), rotation, 11 * S)
    server = SkillServer(Perception(config, models=model_store, transforms=tf))
    frame = _rendered_box()
    plan = server.run("propose_grasp", frame, {"query": "box"})
    assert isinstance(plan, GraspPlan), plan
    assert plan.grasp_in_base is not None and plan.grasp_in_base.pose.frame_id == "base_link"
    at_stamp = (
        OPTICAL_IN_BASE @ np.array(plan.grasp.pose.position) + CAMERA + np.array([0.0, 0.1, 0.0])
    )
    assert np.allclose(plan.grasp_in_base.pose.position, at_stamp, atol=1e-6)
    assert np.allclose(
        plan.grasp_in_base.approach, OPTICAL_IN_BASE @ plan.grasp.approach, atol=1e-6
    )
    late = dataclasses.replace(frame, stamp_ns=20 * S)  # after the last sample: refused
    refused = server.run("propose_grasp", late, {"query": "box"})
    assert isinstance(refused, SkillFailure) and refused.code is FailureCode.TF_UNAVAILABLE
