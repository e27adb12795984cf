"""Approximate time sync: the one pairing policy of live topics and recorded bags."""

from __future__ import annotations

import pytest

from vlaskills.sources.sync import ApproximateSync

MS = 1_000_000  # nanoseconds


def test_pairs_equal_stamps_in_either_order():
    sync = ApproximateSync(["color", "depth"], slop=0.02)
    assert sync.add("depth", 100 * MS, "d1") is None
    matched = sync.add("color", 100 * MS, "c1")
    assert matched is not None
    assert (matched["color"].value, matched["depth"].value) == ("c1", "d1")
    assert sync.add("color", 200 * MS, "c2") is None  # depth for it not there yet
    matched = sync.add("depth", 200 * MS, "d2")
    assert matched is not None and matched["color"].value == "c2"
    assert sync.emitted == 2


@pytest.mark.parametrize(
    ("offset_ms", "pairs"),
    [(0, True), (15, True), (20, True), (21, False), (-21, False), (-5, True)],
)
def test_slop_is_the_largest_stamp_difference(offset_ms, pairs):
    sync = ApproximateSync(["color", "depth"], slop=0.02)
    sync.add("color", 1000 * MS, "c")
    matched = sync.add("depth", (1000 + offset_ms) * MS, "d")
    if offset_ms < 0 and pairs:  # an earlier depth: wait for a closer one, or a later message
        assert matched is None
        matched = sync.add("depth", 1100 * MS, "d-later")
    assert (matched is not None) is pairs


def test_waits_for_a_closer_match_then_takes_the_nearest():
    sync = ApproximateSync(["color", "depth"], slop=0.05)
    sync.add("depth", 90 * MS, "early")
    assert (
        sync.add("color", 100 * MS, "c") is None
    )  # 'early' is within slop, but one at 100 may come
    matched = sync.add("depth", 101 * MS, "close")
    assert matched is not None and matched["depth"].value == "close"


def test_newest_anchor_wins_and_older_ones_are_dropped():
    sync = ApproximateSync(["color", "depth"], slop=0.01)
    for i in range(3):
        sync.add("color", (100 + 10 * i) * MS, f"c{i}")
    matched = sync.add("depth", 120 * MS, "d")
    assert matched is not None and matched["color"].value == "c2"
    assert sync.superseded == 2
    assert sync.add("color", 110 * MS, "late") is None  # older than what was emitted
    assert sync.buffered() == 0


def test_single_stream_emits_every_message():
    sync = ApproximateSync(["color"], slop=0.0)
    assert [sync.add("color", i * MS, i)["color"].value for i in range(1, 4)] == [1, 2, 3]


def test_buffers_stay_bounded_under_a_flood():
    sync = ApproximateSync(["color", "depth"], slop=0.001, queue_size=5)
    for i in range(10_000):  # depth never pairs: stamps 0.5 s off
        sync.add("color", i * 10 * MS, i)
        sync.add("depth", i * 10 * MS + 500 * MS, i)
    assert sync.buffered() <= 10


@pytest.mark.parametrize(
    ("streams", "slop", "queue", "error"),
    [([], 0.1, 5, "streams"), (["c"], -1.0, 5, "slop"), (["c"], 0.1, 0, "queue_size")],
)
def test_bad_settings(streams, slop, queue, error):
    with pytest.raises(ValueError, match=error):
        ApproximateSync(streams, slop, queue)


def test_flush_ends_the_streams_so_the_last_anchor_need_not_wait():
    sync = ApproximateSync(["color", "depth"], slop=0.05)
    sync.add("depth", 99 * MS, "d")
    assert sync.add("color", 100 * MS, "c") is None  # a closer depth might still come
    matched = sync.flush()
    assert matched is not None and (matched["color"].value, matched["depth"].value) == ("c", "d")
    assert sync.flush() is None and sync.buffered() == 0  # each message pairs once
    far = ApproximateSync(["color", "depth"], slop=0.01)
    far.add("depth", 50 * MS, "d")
    far.add("color", 100 * MS, "c")
    assert far.flush() is None  # beyond slop: no set, even at the end
