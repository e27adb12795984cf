"""The perception runtime: one config, one registry, one backend per role, built lazily."""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .backends import Detector, Role, Segmenter, TextMatcher, Verifier, detect_frame
from .config import Config, load_config
from .models import ModelStore, default_cache_dir
from .perception.frame_cache import FrameCache
from .plugins import Registry

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy as np

    from .perception.tf_buffer import TransformSource
    from .timing import RunContext
    from .types import Detections, Frame

__all__ = ["Perception"]


class Perception:
    """What every skill needs: config, backends by role, the model store.

    Construction validates every role's backend name and parameters (so a
    typo in ``--set`` fails before any model loads) but builds nothing heavy;
    a backend is created on first use and loads its weights on ``load()``.
    """

    def __init__(
        self,
        config: Config | None = None,
        registry: Registry | None = None,
        models: ModelStore | None = None,
        frame_cache: FrameCache | None = None,
        transforms: TransformSource | None = None,
    ) -> None:
        self.config = config or Config()
        # camera → config.frames.base_frame at an image's stamp (a TF buffer, e.g. the ROS
        # node's); None: the config's fixed camera transform
        self.transforms = transforms
        self.registry = registry or Registry.discover()
        self.models = models or ModelStore(
            default_cache_dir(self.config.model_cache), self.registry.models or None
        )
        # per-frame results, shared with every runtime derived from this one
        self.frame_cache = frame_cache or FrameCache(self.config.frame_cache.size)
        self._backends: dict[Role, Any] = {}
        # loads started by load_in_background, shared with derived runtimes
        self._loading: dict[Role, threading.Thread] = {}
        for role in Role:
            self.registry.params_for(role, self.config.role(role.value))

    @classmethod
    def from_config(
        cls, path: str | Path | None = None, overrides: Iterable[str] = ()
    ) -> Perception:
        return cls(load_config(path, overrides))

    def derive(self, config: Config) -> Perception:
        """A runtime for ``config`` that shares the loaded backends of unchanged roles.

        Cheap: a retry with a relaxed threshold or another segmenter reuses the
        detector already in memory. The per-frame cache is shared too (its keys hold the config),
        unless ``frame_cache.size`` changed.
        """
        same_size = config.frame_cache.size == self.frame_cache.size
        derived = Perception(
            config,
            self.registry,
            self.models,
            self.frame_cache if same_size else None,
            self.transforms,
        )
        for role, backend in self._backends.items():
            if config.role(role.value) == self.config.role(role.value):
                derived._backends[role] = backend
        derived._loading = self._loading
        return derived

    def uncached(self) -> Perception:
        """This runtime (its loaded backends) without the per-frame cache: for timing
        repeated calls on one frame, which would otherwise measure cache hits."""
        off = dataclasses.replace(self.config.frame_cache, size=0)
        # through the config, so runtimes derived from this one stay uncached too
        return self.derive(dataclasses.replace(self.config, frame_cache=off))

    def load_in_background(self, roles: Iterable[Role]) -> None:
        """Start loading ``roles``' backends, each on its own thread: a one-shot command
        builds the segmenter's session while the detector loads and runs. :meth:`backend`
        waits for a role's load to end; a load that fails is left for the caller's own
        ``load()`` to raise."""
        for role in roles:
            if role in self._loading:
                continue
            thread = threading.Thread(target=_load_quietly, args=(self.backend(role),), daemon=True)
            self._loading[role] = thread
            thread.start()

    def backend(self, role: Role | str) -> Any:
        role = Role(role)
        loading = self._loading.get(role)
        if loading is not None and loading is not threading.current_thread():
            loading.join()
        if role not in self._backends:
            self._backends[role] = self.registry.create(
                role, self.config.role(role.value), self.models
            )
        return self._backends[role]

    def backends_in_use(self) -> list[tuple[Role, str]]:
        """(role, backend name) of every backend the config selects, members of a
        composite backend (``fusion``) included: what ``capabilities`` lists models for."""
        used = []
        for role in Role:
            used.append((role, self.config.role(role.value).backend))
            members = getattr(self.backend(role), "members", ())
            used.extend((role, name) for name, _ in members)
        return used

    def backend_named(self, role: Role | str, name: str) -> Any:
        """A backend other than the configured one, with its default parameters (fallbacks)."""
        from .config import RoleConfig

        return self.registry.create(role, RoleConfig(name), self.models)

    @property
    def detector(self) -> Detector:
        backend: Detector = self.backend(Role.DETECTOR)
        return backend

    @property
    def segmenter(self) -> Segmenter:
        """The configured segmenter; its masks are kept per frame (:attr:`frame_cache`)."""
        backend: Segmenter = self.backend(Role.SEGMENTER)
        return _FrameCachedSegmenter(backend, self.frame_cache, repr(self.config.segmenter))

    def detect(
        self,
        frame: Frame,
        *,
        prompts: Sequence[str] | None = None,
        timings: RunContext | None = None,
    ) -> Detections:
        """The detector's raw candidates on ``frame`` (:func:`~vlaskills.backends.detect_frame`),
        computed once per frame, detector config and prompts (:attr:`frame_cache`): a
        find → verify → localize → grasp on one frame runs the detector once."""
        detector = self.detector
        key = (repr(self.config.detector), None if prompts is None else tuple(prompts))
        return self.frame_cache.get_or_compute(
            frame,
            "detections",
            key,
            lambda: detect_frame(detector, frame, prompts=prompts, timings=timings),
        )

    def warm_up(self) -> dict[str, float]:
        """Load every role's backend and run one forward pass of each on a dummy frame, so
        the first real call costs what later ones do (lazy allocations, onnxruntime's first
        run, the text matcher's encoder). Returns milliseconds per role. Nothing is cached
        in :attr:`frame_cache`."""
        return _warm_up(self)

    @property
    def text_matcher(self) -> TextMatcher:
        backend: TextMatcher = self.backend(Role.TEXT_MATCHER)
        return backend

    @property
    def verifier(self) -> Verifier:
        backend: Verifier = self.backend(Role.VERIFIER)
        return backend


def _load_quietly(backend: Any) -> None:
    try:
        backend.load()
    except Exception:  # the caller's own load() raises it, with its hints
        pass


# the dummy frame of a warm-up: VGA, the size a camera sends; mid-grey with a lighter
# square (a plain image may give a segmenter nothing to do)
_WARM_SIZE = (480, 640)
_WARM_PROMPTS = ("a red object", "a blue object")  # words both colour and CLIP verifiers read


def _warm_up(perception: Perception) -> dict[str, float]:
    import time

    import numpy as np

    from .types import CameraIntrinsics, Frame

    h, w = _WARM_SIZE
    rgb = np.full((h, w, 3), 128, dtype=np.uint8)
    rgb[h // 4 : 3 * h // 4, w // 4 : 3 * w // 4] = 200
    # depth (a wall 1 m away) and intrinsics: a detector that needs them (depth_objects)
    # warms up too instead of failing with NO_DEPTH
    depth = np.ones((h, w), dtype=np.float32)
    frame = Frame(rgb, depth, CameraIntrinsics(525.0, 525.0, (w - 1) / 2, (h - 1) / 2, w, h))
    box = np.array([[w / 4, h / 4, 3 * w / 4, 3 * h / 4]], dtype=np.float32)
    mask = np.zeros((h, w), dtype=bool)
    mask[h // 4 : 3 * h // 4, w // 4 : 3 * w // 4] = True
    spent: dict[str, float] = {}
    for role in Role:
        start = time.perf_counter()
        backend = perception.backend(role)  # not the cached segmenter view: nothing is kept
        backend.load()
        if role is Role.DETECTOR:
            detect_frame(backend, frame)
        elif role is Role.SEGMENTER:
            backend.segment(frame, box)
        elif role is Role.VERIFIER:
            backend.score(frame, box[0], mask, _WARM_PROMPTS)
        elif callable(getattr(backend, "warm", None)):  # the text matcher's encoder
            backend.warm(perception.detector.vocabulary or ())
        spent[role.value] = round((time.perf_counter() - start) * 1000.0, 1)
    return spent


class _FrameCachedSegmenter:
    """A segmenter whose masks are kept per (frame, segmenter config, boxes)."""

    def __init__(self, backend: Segmenter, cache: FrameCache, config_key: str) -> None:
        self._backend = backend
        self._cache = cache
        self._config_key = config_key

    def __getattr__(self, name: str) -> Any:
        return getattr(self._backend, name)

    def load(self) -> None:
        self._backend.load()

    def segment(self, frame: Frame, xyxy: np.ndarray) -> np.ndarray:
        """xyxy: (N, 4) pixels. Returns (N, H, W) bool masks (a copy: callers may edit it)."""
        import numpy as np

        boxes = np.ascontiguousarray(xyxy, dtype=np.float64)
        key = (self._config_key, boxes.shape, boxes.tobytes())
        masks = self._cache.get_or_compute(
            frame, "masks", key, lambda: self._backend.segment(frame, xyxy)
        )
        return masks.copy()
