"""Spatial selectors on synthetic scenes with known positions."""

import pytest

from vlaskills.perception.relations import (
    Placed,
    apply_relation,
    pick_ordinal,
    pick_position,
    rank_superlative,
)

SIZE = (640, 480)


def obj(u, v, w=40, h=40, z=None, extents=None, area=None):
    bbox = (u - w / 2, v - h / 2, u + w / 2, v + h / 2)
    position = None if z is None else ((u - 320) * z / 500, (v - 240) * z / 500, z)
    return Placed(bbox, area if area is not None else int(w * h), position, extents)


def test_left_and_right_flip_with_image_x():
    scene = [obj(100, 240), obj(500, 240), obj(300, 240)]
    assert pick_position(scene, "left", SIZE)[0] == 0
    assert pick_position(scene, "right", SIZE)[0] == 1
    mirrored = [obj(640 - 100, 240), obj(640 - 500, 240), obj(640 - 300, 240)]
    assert pick_position(mirrored, "left", SIZE)[0] == 1
    assert pick_position(mirrored, "right", SIZE)[0] == 0
    assert pick_position(scene, "center", SIZE)[0] == 2


def test_nearest_uses_depth_when_every_object_has_it():
    # object 0 sits lower in the image (2D says nearer) but is farther in depth
    scene = [obj(320, 400, z=2.0), obj(320, 200, z=0.8)]
    assert rank_superlative(scene, "nearest") == [1, 0]
    assert rank_superlative(scene, "farthest") == [0, 1]
    flat = [obj(320, 400), obj(320, 200)]  # no depth: lower in the image is nearer
    assert rank_superlative(flat, "nearest") == [0, 1]


def test_largest_uses_3d_extent_with_depth_and_pixels_without():
    # a small far-away box looks small; a big near... : 3D extent decides with depth
    near_small = obj(200, 240, w=120, h=120, z=0.5, extents=(0.1, 0.1, 0.05))
    far_large = obj(450, 240, w=60, h=60, z=3.0, extents=(0.4, 0.3, 0.1))
    assert rank_superlative([near_small, far_large], "largest") == [1, 0]
    no_depth = [obj(200, 240, w=120, h=120), obj(450, 240, w=60, h=60)]
    assert rank_superlative(no_depth, "largest") == [0, 1]
    assert rank_superlative(no_depth, "smallest") == [1, 0]


@pytest.mark.parametrize(
    ("ordinal", "side", "expected"),
    [
        (1, "left", 0),
        (2, "left", 2),
        (1, "right", 1),
        (2, "right", 2),
        (-1, "right", 0),
        (3, None, 1),
        (4, "left", None),
    ],
)
def test_ordinals_count_from_a_side(ordinal, side, expected):
    scene = [obj(100, 240), obj(500, 240), obj(300, 240)]
    assert pick_ordinal(scene, ordinal, side) == expected


def test_relations_against_a_reference():
    cups = [obj(100, 240), obj(260, 240), obj(560, 240)]
    laptop = [obj(400, 240, w=100)]
    assert apply_relation(cups, "left_of", laptop, SIZE) == [1, 0]
    assert apply_relation(cups, "right_of", laptop, SIZE) == [2]
    assert apply_relation(cups, "next_to", laptop, SIZE)[0] == 1
    on_box = [obj(300, 100), obj(300, 400)]
    box = [obj(300, 250, w=200, h=100)]
    assert apply_relation(on_box, "above", box, SIZE) == [0]
    assert apply_relation(on_box, "below", box, SIZE) == [1]
    front = [obj(200, 240, z=1.0), obj(400, 240, z=3.0)]
    assert apply_relation(front, "in_front_of", [obj(300, 240, z=2.0)], SIZE) == [0]
    assert apply_relation(front, "behind", [obj(300, 240, z=2.0)], SIZE) == [1]


def test_an_object_is_not_its_own_reference():
    same = obj(100, 100)
    assert apply_relation([same], "next_to", [same], SIZE) == []
