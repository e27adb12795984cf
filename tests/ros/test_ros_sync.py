"""The node's latest-frame slot (pure Python); pairing is tested in tests/sources."""

from __future__ import annotations

import threading
import time

from vlaskills.ros.sync import LatestSlot


def test_latest_slot_overwrites_and_readers_wait_for_newer():
    slot: LatestSlot[int] = LatestSlot()
    assert slot.latest() is None and slot.seq == 0
    for v in range(5):
        slot.put(v)
    entry = slot.latest()
    assert entry is not None and (entry.value, entry.seq) == (4, 5)
    assert slot.overwritten == 4
    assert slot.wait_newer(entry.seq, timeout=0.05) is None
    threading.Timer(0.05, slot.put, args=(99,)).start()
    start = time.monotonic()
    newer = slot.wait_newer(entry.seq, timeout=2.0)
    assert newer is not None and newer.value == 99 and time.monotonic() - start < 1.0


def test_latest_slot_wait_stops_on_request():
    slot: LatestSlot[int] = LatestSlot()
    stop = threading.Event()
    threading.Timer(0.05, stop.set).start()
    start = time.monotonic()
    assert slot.wait_newer(0, timeout=5.0, stop=stop.is_set) is None
    assert time.monotonic() - start < 1.0
    slot.put(1)
    slot.clear()
    assert slot.latest() is None and slot.seq == 1  # sequence numbers keep counting
