"""Give freed heap memory back to the operating system when the models go idle.

glibc keeps the pages of freed allocations mapped for reuse: after a find, the
images, crops and numpy temporaries it freed stay in the process' RSS, and the
holes between live blocks are never returned on their own. ``malloc_trim(0)``
hands every free page back (measured on the default chain: 519 -> 472 MB after
a find on the Middlebury frame, 1.4 ms per call; finds with it 365 ms against
357 without, within the machine's noise). The servers call it when the inference
queue empties. Memory that onnxruntime's arenas hold is not free to glibc and stays.

Elsewhere than glibc (musl, macOS) it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
from typing import Any

__all__ = ["return_free_heap"]


@functools.cache
def _malloc_trim() -> Any:
    """glibc's ``malloc_trim``, or None where the C library has none."""
    name = ctypes.util.find_library("c")
    try:
        trim = ctypes.CDLL(name).malloc_trim if name else None
    except (OSError, AttributeError):
        return None
    if trim is not None:
        trim.argtypes = [ctypes.c_size_t]
        trim.restype = ctypes.c_int
    return trim


def return_free_heap() -> bool:
    """Return free heap pages to the OS; True if any were returned (glibc only)."""
    trim = _malloc_trim()
    return bool(trim(0)) if trim is not None else False
