"""The tracker (vlaskills.perception.tracking) and the 3D box of a mask (perception.box3d).

Unit tables on hand-made boxes, then the crossing sequence (tests/perception/crossing.py):
100 rendered frames in which two equal cylinders cross and the far one is hidden
for a dozen frames, detected by the real ``depth_objects`` detector and tracked
through the code the ROS node's continuous mode runs (:mod:`vlaskills.ros.instances`).
Which cup a detection is comes from the renderer's owner image.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest

from tests.perception.crossing import FAR, NEAR, RADIUS, crossing_frames, owner_of
from vlaskills.config import PoseConfig
from vlaskills.eval.raycast import Primitive
from vlaskills.eval.render import Light, Material, render
from vlaskills.perception.box3d import mask_box3d
from vlaskills.perception.tracking import MAX_TRACK_ID, Tracker, TrackerParams, TrackState
from vlaskills.perception_plugins.depth_objects import DepthObjectDetector
from vlaskills.ros.instances import instance_image, instances_of, tracked
from vlaskills.types import CameraIntrinsics

S = 100_000_000  # 0.1 s in nanoseconds


def box(cx: float, cy: float, w: float = 20, h: float = 30) -> list[float]:
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


def test_two_objects_keep_their_ids_while_they_move():
    tracker = Tracker()
    seen = [
        tracker.update([box(50 + 5 * k, 50), box(200 - 5 * k, 80)], ["a", "a"], k * S)
        for k in range(10)
    ]
    assert seen == [(1, 2)] * 10
    assert tracker.state_of(1) is TrackState.CONFIRMED


def test_ids_follow_the_object_not_the_input_order():
    tracker = Tracker()
    assert tracker.update([box(50, 50), box(200, 50)], ["a", "a"], 0) == (1, 2)
    assert tracker.update([box(202, 50), box(52, 50)], ["a", "a"], S) == (2, 1)


def test_a_label_flicker_keeps_the_track_and_its_most_seen_label():
    tracker = Tracker()
    for i in range(3):
        assert tracker.update([box(50, 50)], ["cup"], i * S) == (1,)
    assert tracker.update([box(50, 50)], ["bottle"], 3 * S) == (1,)  # one odd frame
    assert tracker.tracks[0].label == "cup"


def test_a_track_prefers_its_own_label_over_an_equally_near_other():
    tracker = Tracker()
    tracker.update([box(50, 50)], ["cup"], 0)
    # two detections as near to the cup's track, one each side: the cup takes it
    assert tracker.update([box(46, 50), box(54, 50)], ["bottle", "cup"], S) == (2, 1)


def test_strictly_per_label_when_the_change_cost_is_infinite():
    tracker = Tracker(TrackerParams(label_change_cost=math.inf))
    assert tracker.update([box(50, 50)], ["cup"], 0) == (1,)
    assert tracker.update([box(50, 50)], ["bottle"], S) == (2,)


def test_a_tentative_track_dies_at_its_first_miss_a_confirmed_one_coasts():
    tracker = Tracker(TrackerParams(min_hits=2, max_misses=3))
    assert tracker.update([box(50, 50)], ["a"], 0) == (1,)  # tentative
    assert tracker.update([], [], S) == ()
    assert tracker.state_of(1) is None  # a one-frame detection holds no id
    assert tracker.update([box(50, 50)], ["a"], 2 * S) == (2,)
    assert tracker.update([box(50, 50)], ["a"], 3 * S) == (2,)  # confirmed now
    for k in range(4, 7):  # three misses: lost, still kept
        assert tracker.update([], [], k * S) == ()
        assert tracker.state_of(2) is TrackState.LOST
    assert tracker.update([box(50, 50)], ["a"], 7 * S) == (2,)
    assert tracker.state_of(2) is TrackState.CONFIRMED
    for k in range(8, 12):  # four misses: more than max_misses, deleted
        tracker.update([], [], k * S)
    assert tracker.state_of(2) is None
    assert tracker.update([box(50, 50)], ["a"], 12 * S) == (3,)


def test_a_hidden_object_is_found_again_where_its_velocity_takes_it():
    tracker = Tracker(TrackerParams(max_misses=10))
    for k in range(5):  # 15 px per frame to the right (150 px/s)
        assert tracker.update([box(40 + 15 * k, 100)], ["a"], k * S) == (1,)
    for k in range(5, 10):
        tracker.update([], [], k * S)
    # hidden for five frames, it shows again 90 px on: 4.5 box widths from where it was
    assert tracker.update([box(40 + 15 * 10, 100)], ["a"], 10 * S) == (1,)
    still = Tracker(TrackerParams(max_misses=10))  # the same, without the motion model's help
    still.update([box(100, 100)], ["a"], 0)
    still.update([box(100, 100)], ["a"], S)
    assert still.update([box(190, 100)], ["a"], 2 * S) == (2,)


def test_with_depth_two_objects_crossing_in_the_image_stay_apart():
    """A far cup slides behind a near one that stands still; on the frame where only the
    far one is seen, its box lies closer to the near one's track. Depth decides."""

    def run(with_depth: bool) -> tuple[int, ...]:
        tracker = Tracker()
        for k in range(10):  # near at u=146 (z 0.7 m), far from u=50 at 10 px a frame (z 1 m)
            depths = [0.7, 1.0] if with_depth else None
            seen = tracker.update(
                [box(146, 100, 30, 30), box(50 + 10 * k, 100, 30, 30)],
                ["cup", "cup"],
                k * S,
                depths,
            )
            assert seen == (1, 2)
        # the near cup is hidden; the far one shows at u=147 (its track predicts 150)
        return tracker.update(
            [box(147, 100, 30, 30)], ["cup"], 10 * S, [1.0] if with_depth else None
        )

    assert run(with_depth=True) == (2,)
    assert run(with_depth=False) == (1,)  # without depth the nearer box wins: an id swap


def test_reset_forgets_every_track_and_ids_wrap_past_the_mono16_range():
    tracker = Tracker()
    tracker.update([box(50, 50)], ["a"], 0)
    tracker.reset()
    assert tracker.tracks == [] and tracker.update([box(90, 50)], ["a"], S) == (1,)
    tracker._next_id = MAX_TRACK_ID  # wrapping skips the id still in use
    assert tracker.update([box(90, 50), box(300, 50), box(500, 50)], ["a"] * 3, 2 * S) == (
        1,
        MAX_TRACK_ID,
        2,
    )


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("min_iou", 1.5),
        ("max_distance", -1.0),
        ("min_hits", 0),
        ("max_misses", -1),
        ("max_depth_gap_m", 0.0),
        ("velocity_smoothing", 0.0),
    ],
)
def test_params_out_of_range_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        TrackerParams(**{field: value})


def test_mismatched_inputs_are_refused():
    with pytest.raises(ValueError, match="expected 1 labels"):
        Tracker().update([box(1, 1)], [], 0)


def test_the_3d_box_of_a_rendered_box_is_its_visible_surface():
    k = CameraIntrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)
    solid = Primitive("box", np.array([0.05, -0.02, 0.8]), np.eye(3), np.array([0.1, 0.06, 0.04]))
    rendering = render([(solid, Material((0.5, 0.5, 0.5)))], k, Light(), np.random.default_rng(0))
    depth, mask = rendering.depth.astype(np.float32), rendering.mask(0)
    found = mask_box3d(depth, k, mask, min_depth=0.1, max_depth=10.0)
    assert found is not None and found.points == int(mask.sum())
    # head on, the camera sees the front face only: z is that face (0.78), x and y its extent
    assert found.centre == pytest.approx((0.05, -0.02, 0.78), abs=0.004)
    assert found.size[:2] == pytest.approx((0.09, 0.054), abs=0.006)  # 5-95 %: 90 % of it
    assert found.size[2] == pytest.approx(0.0, abs=1e-6)
    assert mask_box3d(depth, k, mask, min_depth=0.1, max_depth=0.5) is None  # out of range
    assert mask_box3d(depth, k, np.zeros_like(mask), min_depth=0.1, max_depth=10.0) is None


@pytest.fixture(scope="module")
def crossing_run():
    """The 100 frames through detector → instances → tracker, as continuous mode runs."""
    detector, tracker, pose = DepthObjectDetector(), Tracker(), PoseConfig()
    frames = []
    for item in crossing_frames(100):
        detections = detector.detect(item.frame.rgb, frame=item.frame)
        found = tracked(tracker, item.frame, instances_of(item.frame, detections, pose))
        frames.append((item, found))
    return frames


def test_ids_stay_with_each_cylinder_through_the_crossing(crossing_run):
    ids = defaultdict(list)  # cup → the ids its "cylinder" detections got, frame by frame
    hidden_frames = 0
    for item, found in crossing_run:
        seen = {owner_of(item.owner, f.mask) for f in found if f.label == "cylinder"}
        hidden_frames += FAR not in seen
        for f in found:
            assert f.mask is not None and f.track_id > 0
            cup = owner_of(item.owner, f.mask)
            if cup is not None and f.label == "cylinder":
                ids[cup].append(f.track_id)
    near, far = set(ids[NEAR]), set(ids[FAR])
    print(f"near cup ids {near}, far cup ids {far}; far cup undetected on {hidden_frames} frames")
    assert len(ids[NEAR]) >= 95 and len(ids[FAR]) >= 75  # seen before, during, after
    assert hidden_frames >= 8  # the far cup really was lost from view
    assert len(near) == 1 and len(far) == 1 and near != far


def test_3d_boxes_and_instance_image_agree_with_the_2d_detections(crossing_run):
    errors = []
    for item, found in crossing_run:
        image = instance_image(found, item.frame.height, item.frame.width)
        assert set(np.unique(image)) - {0} == {f.track_id for f in found}
        for f in found:
            v, u = np.nonzero(image == f.track_id)
            x1, y1, x2, y2 = f.bbox
            assert u.min() >= x1 and u.max() < x2 and v.min() >= y1 and v.max() < y2
            cup = owner_of(item.owner, f.mask)
            assert f.box3d is not None
            if cup is not None and item.occlusion[cup] < 0.05:
                # the box bounds the visible front: its centre is about r/2 nearer
                error = np.asarray(f.box3d.centre) - item.centres[cup]
                errors.append(np.linalg.norm(error))
                assert -RADIUS <= error[2] <= 0.005, (item.index, error)
                assert np.all(np.abs(error[:2]) < 0.008), (item.index, error)
    print(
        f"3D box centre to true centre: median {np.median(errors) * 1000:.1f} mm, "
        f"max {np.max(errors) * 1000:.1f} mm over {len(errors)} unoccluded detections"
    )
    # 3-3.5 cm: 3 cm of it is depth (the front of a 4 cm radius), x and y within 6 mm
    assert len(errors) >= 150 and max(errors) < RADIUS


def test_a_box_eaten_by_an_occluder_leaves_the_velocity_as_it_was():
    tracker = Tracker()
    for i in range(4):  # 20 px wide, moving right at 10 px a frame (100 px/s)
        tracker.update([box(50 + 10 * i, 50)], ["cup"], i * S)
    before = tracker.tracks[0].velocity.copy()
    assert before[0] == pytest.approx(100.0)
    # an occluder eats the box from the right: its centre stops although the cup moves
    tracker.update([[72, 35, 85, 65]], ["cup"], 4 * S)
    assert tracker.tracks[0].velocity == pytest.approx(before)
