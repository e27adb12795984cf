"""Freed heap pages go back to the OS when a server's models go idle."""

from __future__ import annotations

import ctypes.util
from pathlib import Path

import pytest

from vlaskills.runtime import Perception
from vlaskills.serving import SkillServer
from vlaskills.serving.heap import return_free_heap

glibc = pytest.mark.skipif(
    "libc.so" not in (ctypes.util.find_library("c") or ""), reason="malloc_trim is glibc's"
)


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


@glibc
def test_freed_holes_in_the_heap_are_returned():
    # 64 KB blocks come from the heap (below glibc's mmap threshold); freeing every
    # other one leaves 64 MB of holes that glibc keeps mapped until trimmed
    blocks = [bytearray(b"\1" * 65536) for _ in range(2048)]
    del blocks[::2]
    before = _rss_mb()
    assert return_free_heap()
    assert before - _rss_mb() > 32  # most of the 64 MB of holes
    assert len(blocks) == 1024 and blocks[-1][0] == 1  # the live blocks are untouched


def test_a_server_trims_when_its_queue_empties(perception: Perception):
    server = SkillServer(perception)
    assert server.queue._on_idle is return_free_heap
