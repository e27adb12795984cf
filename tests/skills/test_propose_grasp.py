"""ProposeGrasp on analytic poses: strategy by shape, feasibility, frames."""

import math

import numpy as np
import pytest

from vlaskills.config import GraspConfig
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.perception.geometry import quaternion_to_rotation, rotation_to_quaternion
from vlaskills.perception.transforms import StaticTransform
from vlaskills.skills.propose_grasp import Grasp, propose_grasp
from vlaskills.types import Pose6D

CAMERA = "camera_color_optical_frame"


def pose(position, axes, extents, frame=CAMERA):
    rotation = np.column_stack(axes)
    assert np.isclose(np.linalg.det(rotation), 1.0), "test poses must be right-handed"
    return Pose6D(tuple(position), rotation_to_quaternion(rotation), frame, extents=extents)


# optical frame: x right, y down, z forward; up is -y for a level camera
UPRIGHT_BOTTLE = pose((0.1, 0.0, 0.8), [(0, -1, 0), (1, 0, 0), (0, 0, 1)], (0.25, 0.07, 0.03))
FLAT_BOOK = pose((0.0, 0.1, 0.7), [(1, 0, 0), (0, 0, 1), (0, -1, 0)], (0.24, 0.16, 0.03))
WIDE_BOX = pose((0.0, 0.1, 0.7), [(1, 0, 0), (0, 0, 1), (0, -1, 0)], (0.40, 0.30, 0.2))


def _frame_ok(grasp: Grasp):
    r = quaternion_to_rotation(grasp.pose.orientation)
    assert np.isclose(np.linalg.det(r), 1.0) and np.allclose(r.T @ r, np.eye(3), atol=1e-6)
    np.testing.assert_allclose(r[:, 2], grasp.approach, atol=1e-6)  # z is the approach
    back = np.subtract(grasp.pose.position, grasp.pre_grasp.position)
    np.testing.assert_allclose(back, np.multiply(grasp.approach, 0.10), atol=1e-6)


def test_upright_bottle_is_taken_from_the_side():
    grasp = propose_grasp(UPRIGHT_BOTTLE, GraspConfig())
    assert isinstance(grasp, Grasp) and grasp.strategy == "side"
    _frame_ok(grasp)
    assert abs(grasp.approach[1]) < 1e-6  # horizontal
    assert grasp.approach[2] > 0.9  # away from the camera, into the object
    assert grasp.object_width == pytest.approx(0.07) and grasp.width == pytest.approx(0.08)
    # the grasp point sits half a width behind the visible surface
    assert grasp.pose.position[2] == pytest.approx(0.8 + 0.035, abs=1e-3)


def test_flat_book_is_taken_top_down_across_its_narrow_side():
    grasp = propose_grasp(FLAT_BOOK, GraspConfig(max_opening=0.2))
    assert isinstance(grasp, Grasp) and grasp.strategy == "top_down"
    _frame_ok(grasp)
    np.testing.assert_allclose(grasp.approach, (0, 1, 0), atol=1e-6)  # down = +y
    assert grasp.object_width == pytest.approx(0.16)
    closing = quaternion_to_rotation(grasp.pose.orientation)[:, 1]
    assert abs(closing[2]) == pytest.approx(1.0)  # across the 16 cm axis (camera z)


def test_too_wide_for_the_gripper_is_infeasible_with_evidence():
    failure = propose_grasp(WIDE_BOX, GraspConfig())
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.GRASP_INFEASIBLE
    assert failure.evidence["needed_opening"] == pytest.approx(0.31)
    assert failure.evidence["max_opening"] == 0.085 and failure.hints


def test_out_of_reach_with_a_base_transform():
    # camera 1 m above the base origin looking forward; its optical axes rotated into the base
    to_base = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # optical → base (x fwd, z up)
    base = StaticTransform("base_link", CAMERA, (0.0, 0.0, 1.0), rotation_to_quaternion(to_base))
    far = pose((0.0, 0.0, 2.5), [(0, -1, 0), (1, 0, 0), (0, 0, 1)], (0.2, 0.06, 0.03))
    failure = propose_grasp(far, GraspConfig(max_reach=1.2), base)
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.OUT_OF_RANGE
    near = pose((0.0, 0.0, 0.6), [(0, -1, 0), (1, 0, 0), (0, 0, 1)], (0.2, 0.06, 0.03))
    grasp = propose_grasp(near, GraspConfig(max_reach=1.2), base)
    assert isinstance(grasp, Grasp) and grasp.strategy == "side"
    in_base = base.vector(grasp.approach)
    assert abs(in_base[2]) < 1e-6 and in_base[0] > 0.99  # horizontal, forward


def test_tilted_camera_uses_the_base_vertical():
    tilt = math.radians(40)  # camera pitched down 40°: image -y is no longer up
    c, s = math.cos(tilt), math.sin(tilt)
    to_base = np.array([[0, -s, c], [-1, 0, 0], [0, -c, -s]], float)
    base = StaticTransform("base_link", CAMERA, (0.0, 0.0, 1.2), rotation_to_quaternion(to_base))
    up_in_camera = base.inverse().vector((0, 0, 1))
    side = np.cross(up_in_camera, (1, 0, 0))
    bottle = pose(
        (0.0, 0.3, 0.8), [tuple(up_in_camera), (1, 0, 0), tuple(side)], (0.25, 0.07, 0.03)
    )
    grasp = propose_grasp(bottle, GraspConfig(), base)
    assert isinstance(grasp, Grasp) and grasp.strategy == "side"
    assert abs(float(np.dot(grasp.approach, up_in_camera))) < 1e-6


def test_transform_round_trip():
    q = rotation_to_quaternion(np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    t = StaticTransform("base_link", CAMERA, (0.1, -0.2, 1.0), q)
    p = Pose6D((0.3, 0.1, 0.9), (0, 0, 0, 1), CAMERA)
    back = t.inverse().pose(t.pose(p))
    np.testing.assert_allclose(back.position, p.position, atol=1e-9)
    assert t.pose(p).frame_id == "base_link" and back.frame_id == CAMERA
