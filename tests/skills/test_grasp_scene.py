"""propose_grasp checks its fingers and approach against the table and the neighbours.

Rendered tabletop scenes (the eval's ray caster, exact depth unless said): a camera
0.75 m from the table pitched down 45 degrees, its pose in the table frame configured
(so up is known), objects given by their labelled masks and boxes as a find would hand
them over (the other objects as what the find saw).
"""

from __future__ import annotations

import numpy as np
import pytest

from vlaskills.config import override_config
from vlaskills.eval.noise import NOISE_PRESETS, apply_noise
from vlaskills.eval.raycast import Primitive
from vlaskills.eval.render import Light, Material, render
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.jsonio import outcome_to_json
from vlaskills.perception.geometry import rotation_to_quaternion
from vlaskills.perception.grasp_scene import finger_corners
from vlaskills.skills.localize_pose import Localization, base_transform, localize_pose
from vlaskills.skills.propose_grasp import Grasp, grasp_scene, propose_grasp
from vlaskills.skills.results import FoundObject
from vlaskills.types import CameraIntrinsics, Detections, Frame

K = CameraIntrinsics(615.0, 615.0, 319.5, 239.5, 640, 480)
_A = np.radians(45.0)
FORWARD = np.array([0.0, np.cos(_A), -np.sin(_A)])
RIGHT = np.array([1.0, 0.0, 0.0])
ROTATION = np.column_stack([RIGHT, np.cross(FORWARD, RIGHT), FORWARD])  # camera axes, world
POSITION = -FORWARD * 0.75 + np.array([0.0, 0.0, 0.05])
TABLE = Material((0.62, 0.45, 0.3))
RED, BLUE, GREEN = Material((0.7, 0.1, 0.1)), Material((0.1, 0.2, 0.7)), Material((0.1, 0.6, 0.2))
CAN = ("cylinder", (0.0, 0.0, 0.06), (0.066, 0.066, 0.12))


def _prim(kind, centre, dims):
    return Primitive(kind, ROTATION.T @ (np.asarray(centre) - POSITION), ROTATION.T, dims)


def _scene(objects, noise=None):
    """objects: [(label, kind, world centre, dims, material)] on a table top at z = 0."""
    items = [(_prim(kind, c, d), m) for _, kind, c, d, m in objects]
    items.append((_prim("box", (0.0, 0.1, -0.02), (1.2, 0.9, 0.04)), TABLE))
    rendering = render(items, K, Light(), np.random.default_rng(0))
    depth = rendering.depth.astype(np.float32)
    if noise:
        depth = apply_noise(NOISE_PRESETS[noise], rendering, K, np.random.default_rng(1))
    frame = Frame(rendering.rgb, depth, K)
    found = []
    for i, (label, *_) in enumerate(objects):
        mask = rendering.mask(i)
        v, u = np.nonzero(mask)
        box = (float(u.min()), float(v.min()), float(u.max() + 1), float(v.max() + 1))
        found.append(FoundObject(box, 0.9, label, label, mask, "truth"))
    return frame, found


@pytest.fixture(scope="module")
def runtime(perception):
    qx, qy, qz, qw = rotation_to_quaternion(ROTATION)
    overrides = [
        "frames.base_frame=table",
        "frames.camera_translation=[{:.6f}, {:.6f}, {:.6f}]".format(*POSITION),
        f"frames.camera_rotation=[{qx:.8f}, {qy:.8f}, {qz:.8f}, {qw:.8f}]",
    ]
    return perception.derive(override_config(perception.config, overrides))


def _plan(runtime, frame, found, target=0, config=None):
    """(located, grasp or failure) for ``found[target]``, the others as what was seen."""
    seen = Detections(
        np.array([f.bbox for f in found], np.float32),
        np.array([f.score for f in found]),
        tuple(f.label for f in found),
    )
    located = localize_pose(runtime, frame, found[target], seen)
    assert isinstance(located, Localization), located
    config = config or runtime.config.grasp
    base = base_transform(runtime, frame)
    scene = grasp_scene(frame, located, config, base)
    return located, scene, propose_grasp(located.pose, config, base, scene)


def _world(point):
    return ROTATION @ np.asarray(point) + POSITION


@pytest.mark.parametrize("noise", [None, "realistic"])
def test_an_object_alone_gets_a_grasp_at_its_axis(runtime, noise):
    frame, found = _scene([("can", *CAN, RED)], noise)
    located, scene, grasp = _plan(runtime, frame, found)
    assert isinstance(grasp, Grasp), grasp.message
    assert grasp.strategy == "side" and located.pose.centre.method == "cylinder_axis"
    assert np.linalg.norm(_world(grasp.pose.position)[:2]) < 0.01  # at the axis
    assert scene is not None and scene.support_normal is not None
    assert scene.object_top == pytest.approx(0.12, abs=0.01)


def test_a_neighbour_on_the_grasp_side_sends_the_grasp_round(runtime):
    """A box 8 mm to the right of the can: a finger needs 15 mm there (5 mm clearance and
    the 10 mm finger), so the side grasp from the camera and the top-down one (both close
    across the view) are out; the can is round: it is taken from the left."""
    box = ("box", "box", (0.033 + 0.008 + 0.04, 0.0, 0.05), (0.08, 0.08, 0.10), BLUE)
    frame, found = _scene([("can", *CAN, RED), box])
    _, _, grasp = _plan(runtime, frame, found)
    assert isinstance(grasp, Grasp), grasp.message
    approach = ROTATION @ np.asarray(grasp.approach)
    assert approach[0] > 0.9  # from the left (world +x), away from the box


def test_neighbours_on_both_sides_make_it_infeasible_naming_them(runtime):
    left = ("book", "box", (-(0.033 + 0.008 + 0.04), 0.0, 0.05), (0.08, 0.08, 0.10), GREEN)
    right = ("box", "box", (0.033 + 0.008 + 0.04, 0.0, 0.05), (0.08, 0.08, 0.10), BLUE)
    frame, found = _scene([("can", *CAN, RED), left, right])
    _, _, failure = _plan(runtime, frame, found)
    assert isinstance(failure, SkillFailure), failure
    assert failure.code is FailureCode.GRASP_INFEASIBLE
    named = {o["what"] for o in failure.evidence["obstacles"]}
    assert named <= {"book", "box"} and named
    near = min(failure.evidence["obstacles"], key=lambda o: o["clearance_mm"])
    assert 4.0 <= near["clearance_mm"] <= 12.0  # the 8 mm gap, as the depth points see it
    assert near["bbox"] in ([list(f.bbox) for f in found[1:]])
    tried = {t["strategy"] for t in failure.evidence["tried"]}
    assert tried == {"side", "top_down"} and len(failure.evidence["tried"]) >= 3
    actions = {h.action.value for h in failure.hints}
    assert "move_camera" in actions and failure.message.startswith("every grasp")
    assert "would hit the" in failure.to_json()["message"]


def test_without_the_scene_check_the_neighbour_is_ignored(runtime):
    right = ("box", "box", (0.033 + 0.008 + 0.04, 0.0, 0.05), (0.08, 0.08, 0.10), BLUE)
    frame, found = _scene([("can", *CAN, RED), right])
    config = runtime.config.grasp.__class__(**{**vars(runtime.config.grasp), "check_scene": False})
    _, scene, grasp = _plan(runtime, frame, found, config=config)
    assert scene is None and isinstance(grasp, Grasp) and grasp.strategy == "side"
    assert abs((ROTATION @ np.asarray(grasp.approach))[0]) < 0.1  # from the camera


def test_fingers_that_would_go_below_the_table_are_lifted(runtime):
    """A 2.5 cm flat box: top-down, finger_depth 3 cm capped at half its height, the
    fingertips 1 cm further: 2.5 mm above the table, under the 5 mm margin."""
    flat = ("box", "box", (0.0, 0.0, 0.0125), (0.12, 0.07, 0.025), BLUE)
    frame, found = _scene([flat])
    located, _, grasp = _plan(runtime, frame, found)
    assert isinstance(grasp, Grasp), grasp.message
    assert grasp.strategy == "top_down"
    config = runtime.config.grasp
    base = base_transform(runtime, frame)
    unchecked = propose_grasp(located.pose, config, base)
    lift = _world(grasp.pose.position)[2] - _world(unchecked.pose.position)[2]
    assert lift > 0.001
    rotation = np.column_stack(
        [np.cross(grasp_closing(grasp), grasp.approach), grasp_closing(grasp), grasp.approach]
    )
    from vlaskills.perception.grasp_scene import Gripper

    gripper = Gripper(
        grasp.width, config.finger_width, config.finger_thickness, config.finger_length
    )
    corners = finger_corners(np.asarray(grasp.pose.position), rotation, gripper)
    lowest = min(_world(c)[2] for c in corners)
    assert lowest >= config.support_margin - 0.002  # above the table top (z = 0)


def grasp_closing(grasp):
    from vlaskills.perception.geometry import quaternion_to_rotation

    return quaternion_to_rotation(grasp.pose.orientation)[:, 1]


def test_too_flat_to_lift_is_infeasible_with_the_support_as_obstacle(runtime):
    plate = ("book", "box", (0.0, 0.0, 0.006), (0.12, 0.07, 0.012), GREEN)
    frame, found = _scene([plate])
    _, _, failure = _plan(runtime, frame, found)
    assert isinstance(failure, SkillFailure), failure
    assert failure.code is FailureCode.GRASP_INFEASIBLE
    assert failure.evidence["obstacles"][0]["what"] == "support surface"
    assert failure.evidence["obstacles"][0]["clearance_mm"] < 5.0


def test_the_skill_table_answers_with_the_obstacle(runtime, tmp_path):
    """Through run_skill (the faces' one path), with an annotations detector."""
    import json

    from vlaskills.skills.registry import run_skill

    left = ("book", "box", (-(0.033 + 0.008 + 0.04), 0.0, 0.05), (0.08, 0.08, 0.10), GREEN)
    right = ("box", "box", (0.033 + 0.008 + 0.04, 0.0, 0.05), (0.08, 0.08, 0.10), BLUE)
    frame, found = _scene([("can", *CAN, RED), left, right])
    annotations = tmp_path / "boxes.json"
    rows = [{"label": f.label, "bbox": list(f.bbox), "score": 0.9} for f in found]
    annotations.write_text(json.dumps({"boxes": rows}))
    config = override_config(
        runtime.config,
        ["detector.backend=annotations", f"detector.annotations.path={annotations}"],
    )
    outcome = run_skill("propose_grasp", runtime.derive(config), frame, {"query": "can"})
    assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.GRASP_INFEASIBLE
    assert {o["what"] for o in outcome.evidence["obstacles"]} <= {"book", "box"}
    assert outcome.evidence["target"]["label"] == "can"
    assert json.dumps(outcome.to_json())  # JSON-ready evidence
    _ = outcome_to_json  # the success shape is covered by test_propose_grasp
