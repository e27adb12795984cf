"""The skill table behind every face: arguments, schemas, outcomes on real frames."""

import numpy as np
import pytest

from vlaskills import Detections, hookimpl
from vlaskills.config import load_config
from vlaskills.failures import FailureCode, InputError, SkillFailure
from vlaskills.jsonio import envelope
from vlaskills.perception.boxes import box_iou
from vlaskills.plugins import Registry
from vlaskills.runtime import Perception
from vlaskills.skills.localize_pose import Localization
from vlaskills.skills.registry import SKILLS, GraspPlan, VerifiedObject, args_schema, run_skill
from vlaskills.tree import FindObject, run_tree
from vlaskills.types import Frame

pytestmark = pytest.mark.model

# Hand labels (eval/real, xyxy): the red cup on skimage's coffee (600x400), and the
# motorcycle (label 6) of the native 741x500 Middlebury frame scaled to the 640x480 fixture.
COFFEE_CUP = (174, 19, 408, 306)
MOTORCYCLE = (93 * 640 / 741, 15 * 480 / 500, 683 * 640 / 741, 450 * 480 / 500)


def overlap(a, b) -> float:
    return float(box_iou(np.array([a]), np.array([b]))[0, 0])


def test_every_skill_has_a_schema_with_descriptions():
    assert set(SKILLS) == {
        "find_object",
        "ground_query",
        "localize_pose",
        "verify_object",
        "propose_grasp",
    }
    for spec in SKILLS.values():
        schema = args_schema(spec.args)
        assert schema["type"] == "object" and schema["additionalProperties"] is False
        assert all("description" in p for p in schema["properties"].values())
    verify = args_schema(SKILLS["verify_object"].args)
    assert verify["required"] == ["description"]
    assert verify["properties"]["box"] == {
        "type": "array",
        "items": {"type": "number"},
        "description": verify["properties"]["box"]["description"],
        "default": [],
    }


@pytest.mark.parametrize(
    ("name", "args", "message"),
    [
        ("find_object", {}, "missing argument 'query'"),
        ("find_object", {"query": 3}, "argument 'query': expected a string"),
        ("find_object", {"query": "cup", "colour": "red"}, "unknown argument 'colour'"),
        ("propose_grasp", {"query": "cup", "max_opening": "wide"}, "'max_opening'"),
        ("teleport", {"query": "cup"}, "unknown skill 'teleport'"),
    ],
)
def test_bad_arguments_name_the_argument(perception, coffee, name, args, message):
    with pytest.raises(InputError, match=message):
        run_skill(name, perception, coffee, args)


def test_outcomes_on_real_frames_serialise(perception, coffee, motorcycle, model_store):
    verified = run_skill("verify_object", perception, coffee, {"description": "red cup"})
    assert isinstance(verified, VerifiedObject) and verified.target.label == "cup"
    assert verified.verification.passed and overlap(verified.target.bbox, COFFEE_CUP) >= 0.5
    boxed = run_skill(
        "verify_object", perception, coffee, {"description": "red cup", "box": [178, 18, 418, 305]}
    )
    assert isinstance(boxed, VerifiedObject) and boxed.verification.passed
    relaxed = Perception(
        load_config(overrides=["detection.score_threshold=0.15", "grasp.max_opening=1.0"]),
        models=model_store,
    )
    located = run_skill("localize_pose", relaxed, motorcycle, {"query": "motorcycle"})
    assert isinstance(located, Localization) and located.target.label == "motorcycle"
    assert overlap(located.target.bbox, MOTORCYCLE) >= 0.7 and located.pose.position[2] > 1
    plan = run_skill("propose_grasp", relaxed, motorcycle, {"query": "motorcycle"})
    assert isinstance(plan, GraspPlan) and plan.localization.target.label == "motorcycle"
    for outcome, skill in (
        (verified, "verify_object"),
        (located, "localize_pose"),
        (plan, "propose_grasp"),
    ):
        payload = envelope(skill, outcome)
        assert payload["ok"] is True and payload["result"]
    assert "grasp" in envelope("propose_grasp", plan)["result"]


def test_base_frame_poses_when_a_transform_is_configured(model_store, motorcycle):
    config = load_config(
        overrides=[
            "detection.score_threshold=0.15",
            "frames.base_frame=base_link",
            "frames.camera_translation=[0.0, 0.0, 1.0]",
            "frames.camera_rotation=[-0.5, 0.5, -0.5, 0.5]",  # optical → x forward, z up
        ]
    )
    located = run_skill(
        "localize_pose", Perception(config, models=model_store), motorcycle, {"query": "motorcycle"}
    )
    assert isinstance(located, Localization) and located.pose_in_base is not None
    assert located.target.label == "motorcycle"
    cam, base = located.pose.position, located.pose_in_base.position
    assert located.pose_in_base.frame_id == "base_link"
    np.testing.assert_allclose(base, (cam[2], -cam[0], 1.0 - cam[1]), atol=1e-6)


@pytest.mark.parametrize(
    ("frame_kind", "code"),
    [("no depth", FailureCode.NO_DEPTH), ("no intrinsics", FailureCode.NO_CAMERA_INFO)],
)
def test_localize_needs_depth_and_intrinsics(perception, motorcycle, frame_kind, code):
    if frame_kind == "no depth":
        frame = Frame(rgb=motorcycle.rgb, intrinsics=motorcycle.intrinsics)
    else:
        frame = Frame(rgb=motorcycle.rgb, depth=motorcycle.depth)
    failure = run_skill("localize_pose", perception, frame, {"query": "motorcycle"})
    assert isinstance(failure, SkillFailure) and failure.code is code


def test_an_object_beyond_max_depth_is_out_of_range(model_store, motorcycle):
    # the motorcycle stands about 2.4 m from the camera
    config = load_config(overrides=["detection.score_threshold=0.15", "pose.max_depth=2.0"])
    failure = run_skill(
        "localize_pose", Perception(config, models=model_store), motorcycle, {"query": "motorcycle"}
    )
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.OUT_OF_RANGE, failure


class Exploding:
    vocabulary = ("thing",)

    def __init__(self, params, models):
        pass

    def load(self):
        pass

    def detect(self, rgb, *, prompts=None, timings=None):
        raise RuntimeError("the accelerator fell off the bus")


class ExplodingPlugin:
    @hookimpl
    def register_detectors(self, register):
        register("exploding", Exploding)


def test_a_backend_crash_is_a_backend_error_at_the_root(model_store, coffee):
    registry = Registry.discover(entry_points=False, extra=[ExplodingPlugin()])
    perception = Perception(
        load_config(overrides=["detector.backend=exploding"]), registry, model_store
    )
    outcome = run_tree(
        FindObject("find", "ns_boom", "thing"), perception, coffee, namespace="ns_boom"
    )
    assert outcome.failure.code is FailureCode.BACKEND_ERROR
    assert "fell off the bus" in outcome.failure.message
    assert outcome.failure.evidence["leaf"] == "find"


def test_empty_detections_are_fine(model_store, coffee):
    class Blind(Exploding):
        def detect(self, rgb, *, prompts=None, timings=None):
            return Detections.empty()

    class BlindPlugin:
        @hookimpl
        def register_detectors(self, register):
            register("blind", Blind)

    registry = Registry.discover(entry_points=False, extra=[BlindPlugin()])
    perception = Perception(
        load_config(overrides=["detector.backend=blind"]), registry, model_store
    )
    failure = run_skill("find_object", perception, coffee, {"query": "thing"})
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.NOT_FOUND
    assert "saw: nothing" in failure.message
