"""A directory of images (and optional depth) replayed as a camera.

Layout: ``NAME.png|.jpg`` colour images replayed in name order, optional
``NAME_depth.png`` (16-bit, scaled by ``depth_scale``) or ``NAME_depth.npy``
(metres) beside each, and optional ``intrinsics.txt`` holding ``fx,fy,cx,cy``.
A frame's ``source`` is ``"<camera name>:<index> (<image file name>)"``; its
``stamp_ns`` the time it was served (stepping) or was due (on the clock).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..failures import InputError
from ..types import Frame
from .files import load_frame

__all__ = ["DEFAULT_FRAME_ID", "IMAGE_SUFFIXES", "DirectoryCamera"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
DEFAULT_FRAME_ID = "camera_color_optical_frame"


@dataclass(frozen=True)
class _Entry:
    image: Path
    depth: Path | None


class DirectoryCamera:
    """A directory of images (and optional depth) replayed as a camera.

    ``fps`` 0 steps: every ``latest()`` returns the next frame (in name order,
    looping), so a run is reproducible. ``fps`` > 0 replays on the wall clock
    like a live camera: ``latest()`` is the frame due now.
    """

    def __init__(
        self,
        path: str | Path,
        name: str = "camera",
        *,
        fps: float = 0.0,
        depth_scale: float = 0.001,
        intrinsics: str | None = None,
        frame_id: str = DEFAULT_FRAME_ID,
    ) -> None:
        if not name or ":" in name:
            raise InputError(f"camera name {name!r}: expected a name without ':'")
        self.path = Path(path)
        self.name = name
        self.fps = fps
        self.depth_scale = depth_scale
        self.frame_id = frame_id
        if not self.path.is_dir():
            raise InputError(f"camera directory {self.path} does not exist")
        self.entries = self._scan()
        if not self.entries:
            raise InputError(
                f"camera directory {self.path} has no images ({', '.join(IMAGE_SUFFIXES)})"
            )
        k_file = self.path / "intrinsics.txt"
        self.intrinsics = intrinsics or (k_file.read_text().strip() if k_file.exists() else None)
        self._lock = threading.Lock()
        self._next = 0
        self._start_ns = time.time_ns()
        self._cache: tuple[int, Frame] | None = None

    def _scan(self) -> list[_Entry]:
        entries = []
        for image in sorted(self.path.iterdir()):
            if image.suffix.lower() not in IMAGE_SUFFIXES or image.stem.endswith("_depth"):
                continue
            depth = next(
                (
                    d
                    for d in (image.with_name(f"{image.stem}_depth{s}") for s in (".png", ".npy"))
                    if d.exists()
                ),
                None,
            )
            entries.append(_Entry(image, depth))
        return entries

    def latest(self) -> Frame:
        with self._lock:
            now_ns = time.time_ns()
            if self.fps > 0:
                tick = int((now_ns - self._start_ns) * 1e-9 * self.fps)
                index = tick % len(self.entries)
                stamp_ns = self._start_ns + round(tick * 1e9 / self.fps)
            else:
                index, stamp_ns = self._next, now_ns
                self._next = (self._next + 1) % len(self.entries)
            frame = self._load(index)
        source = f"{self.name}:{index} ({self.entries[index].image.name})"
        return dataclasses.replace(frame, stamp_ns=stamp_ns, source=source)

    def _load(self, index: int) -> Frame:
        if self._cache is not None and self._cache[0] == index:
            return self._cache[1]
        entry = self.entries[index]
        # intrinsics without depth are still the camera's (relations, pixel rays)
        frame = load_frame(
            entry.image, entry.depth, self.intrinsics, self.depth_scale, self.frame_id
        )
        self._cache = (index, frame)
        return frame

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": "directory",
            "path": str(self.path),
            "frames": len(self.entries),
            "with_depth": sum(e.depth is not None for e in self.entries),
            "intrinsics": self.intrinsics is not None,
            "mode": f"replay at {self.fps:g} fps" if self.fps > 0 else "next frame per call",
        }
