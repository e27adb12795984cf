"""The query grammar on the phrases robots hear (a table of 40+ queries)."""

import pytest

from vlaskills.perception.query_parser import Relation, parse_query

# query → expected fields (only the fields named are checked; the rest must be empty)
CASES = [
    ("cup", {"noun": "cup"}),
    ("coffee cup", {"noun": "coffee cup"}),
    ("the mug", {"noun": "mug", "quantifier": "the"}),
    ("any bottle", {"noun": "bottle", "quantifier": "any"}),
    ("a bottle", {"noun": "bottle", "quantifier": "a"}),
    ("the red cup", {"noun": "cup", "colours": ("red",), "quantifier": "the"}),
    (
        "the red cup on the left",
        {"noun": "cup", "colours": ("red",), "position": "left", "quantifier": "the"},
    ),
    (
        "the green mug on the right",
        {"noun": "mug", "colours": ("green",), "position": "right", "quantifier": "the"},
    ),
    ("the person in the middle", {"noun": "person", "position": "center", "quantifier": "the"}),
    ("the box at the top", {"noun": "box", "position": "top", "quantifier": "the"}),
    (
        "the bottle nearest to the robot",
        {"noun": "bottle", "superlative": "nearest", "quantifier": "the"},
    ),
    ("the bottle closest to me", {"noun": "bottle", "superlative": "nearest", "quantifier": "the"}),
    ("the nearest bottle", {"noun": "bottle", "superlative": "nearest", "quantifier": "the"}),
    ("the closest person", {"noun": "person", "superlative": "nearest", "quantifier": "the"}),
    ("the farthest chair", {"noun": "chair", "superlative": "farthest", "quantifier": "the"}),
    (
        "the largest object on the shelf",
        {
            "noun": "object",
            "superlative": "largest",
            "relation": Relation("on", "shelf"),
            "quantifier": "the",
        },
    ),
    ("the biggest box", {"noun": "box", "superlative": "largest", "quantifier": "the"}),
    ("the smallest cup", {"noun": "cup", "superlative": "smallest", "quantifier": "the"}),
    ("the leftmost box", {"noun": "box", "superlative": "leftmost", "quantifier": "the"}),
    ("the rightmost chair", {"noun": "chair", "superlative": "rightmost", "quantifier": "the"}),
    (
        "the second box from the right",
        {"noun": "box", "ordinal": 2, "ordinal_from": "right", "quantifier": "the"},
    ),
    (
        "the third book from the left",
        {"noun": "book", "ordinal": 3, "ordinal_from": "left", "quantifier": "the"},
    ),
    ("the first bottle", {"noun": "bottle", "ordinal": 1, "quantifier": "the"}),
    ("2nd box from left", {"noun": "box", "ordinal": 2, "ordinal_from": "left"}),
    # an ordinal is never read as part of the noun ("eighth box" is no object)
    (
        "the eighth box from the left",
        {"noun": "box", "ordinal": 8, "ordinal_from": "left", "quantifier": "the"},
    ),
    ("the 21st cup", {"noun": "cup", "ordinal": 21, "quantifier": "the"}),
    (
        "the last box on the right",
        {"noun": "box", "ordinal": -1, "ordinal_from": "right", "quantifier": "the"},
    ),
    (
        "the mug next to the laptop",
        {"noun": "mug", "relation": Relation("next_to", "laptop"), "quantifier": "the"},
    ),
    (
        "the cup beside the bottle",
        {"noun": "cup", "relation": Relation("next_to", "bottle"), "quantifier": "the"},
    ),
    (
        "the cup near the laptop",
        {"noun": "cup", "relation": Relation("next_to", "laptop"), "quantifier": "the"},
    ),
    (
        "the cup left of the bottle",
        {"noun": "cup", "relation": Relation("left_of", "bottle"), "quantifier": "the"},
    ),
    (
        "the red cup to the left of the bottle",
        {
            "noun": "cup",
            "colours": ("red",),
            "relation": Relation("left_of", "bottle"),
            "quantifier": "the",
        },
    ),
    (
        "the book to the right of the laptop",
        {"noun": "book", "relation": Relation("right_of", "laptop"), "quantifier": "the"},
    ),
    (
        "the cup in front of the laptop",
        {"noun": "cup", "relation": Relation("in_front_of", "laptop"), "quantifier": "the"},
    ),
    (
        "the bottle behind the box",
        {"noun": "bottle", "relation": Relation("behind", "box"), "quantifier": "the"},
    ),
    (
        "the box above the table",
        {"noun": "box", "relation": Relation("above", "table"), "quantifier": "the"},
    ),
    (
        "the box under the table",
        {"noun": "box", "relation": Relation("below", "table"), "quantifier": "the"},
    ),
    (
        "the cup on the table",
        {"noun": "cup", "relation": Relation("on", "table"), "quantifier": "the"},
    ),
    (
        "the mug on top of the box",
        {"noun": "mug", "relation": Relation("on", "box"), "quantifier": "the"},
    ),
    (
        "the cup nearest to the laptop",
        {"noun": "cup", "relation": Relation("nearest_to", "laptop"), "quantifier": "the"},
    ),
    (
        "grasp the red apple on the counter",
        {
            "noun": "apple",
            "colours": ("red",),
            "relation": Relation("on", "counter"),
            "quantifier": "the",
            "ignored": ("grasp",),
        },
    ),
    (
        "pick up the blue bottle",
        {"noun": "bottle", "colours": ("blue",), "quantifier": "the", "ignored": ("pick", "up")},
    ),
    ("find me a mug", {"noun": "mug", "quantifier": "a", "ignored": ("find", "me")}),
    (
        "the small red box",
        {"noun": "box", "size": "small", "colours": ("red",), "quantifier": "the"},
    ),
    ("the big box", {"noun": "box", "size": "large", "quantifier": "the"}),
    ("the grey chair", {"noun": "chair", "colours": ("gray",), "quantifier": "the"}),
    ("the left cup", {"noun": "cup", "position": "left", "quantifier": "the"}),
    ("the red and white mug", {"noun": "mug", "colours": ("red", "white"), "quantifier": "the"}),
    (
        "the bottle between the cup and the laptop",
        {
            "noun": "bottle",
            "quantifier": "the",
            "unparsed": ("between", "the", "cup", "and", "the", "laptop"),
        },
    ),
    ("water bottle on the right side", {"noun": "water bottle", "position": "right"}),
    ("", {"noun": "object"}),
]

DEFAULTS = {
    "colours": (),
    "size": None,
    "superlative": None,
    "ordinal": None,
    "ordinal_from": None,
    "position": None,
    "relation": None,
    "quantifier": None,
    "ignored": (),
    "unparsed": (),
}


@pytest.mark.parametrize(("query", "expected"), CASES, ids=[q or "<empty>" for q, _ in CASES])
def test_query_table(query, expected):
    parsed = parse_query(query)
    for field, default in {**DEFAULTS, **expected}.items():
        assert getattr(parsed, field) == default, f"{field} of {query!r}"


def test_table_is_large_enough():
    assert len(CASES) >= 40


def test_plain_queries_need_no_grounding():
    assert parse_query("the coffee cup").is_plain
    assert not parse_query("the red cup").is_plain
    assert not parse_query("the cup next to the laptop").is_plain
