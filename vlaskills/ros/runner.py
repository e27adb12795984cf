"""Running skills for the node: one runtime, one inference at a time, per-goal overrides.

The node's actions and its continuous mode both come here, so a skill runs
through :func:`vlaskills.skills.registry.run_skill` exactly as the CLI and the
MCP server run it. Inference is serialised by one lock (backends are not
assumed thread-safe, and two inferences on 2 cores would only slow each
other). Pure Python: tests drive it without rclpy.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..backends import Role
from ..config import Config, FramesConfig, override_config
from ..failures import BackendError, FailureCode, SkillFailure, VlaskillsError
from ..overrides import check_call_overrides
from ..perception.boxes import select
from ..runtime import Perception
from ..skills.registry import Outcome, run_skill
from ..timing import RunContext
from ..types import Detections, Frame

__all__ = ["SkillRunner"]

log = logging.getLogger("vlaskills.ros")

_DERIVED_CACHE = 8


class SkillRunner:
    """The node's runtime: loads and frees models, runs skills and plain detection."""

    def __init__(self, config: Config, perception: Perception | None = None) -> None:
        self.perception = perception or Perception(config)
        self.lock = threading.Lock()  # one inference at a time
        self._derived: dict[tuple[str, ...], Perception] = {}

    @property
    def config(self) -> Config:
        return self.perception.config

    def load(self) -> None:
        """Load every role's backend (models) now; BackendError names what is missing."""
        with self.lock:
            for role in Role:
                self.perception.backend(role).load()

    def unload(self) -> None:
        """Free the models: a fresh runtime with the same config (backends rebuilt lazily)."""
        with self.lock:
            p = self.perception
            self.perception = Perception(p.config, p.registry, p.models)
            self._derived.clear()

    def set_config(self, config: Config) -> None:
        """Switch to ``config``, keeping the loaded backends of unchanged roles."""
        with self.lock:
            self.perception = self.perception.derive(config)
            self._derived.clear()

    def perception_for(
        self, overrides: Sequence[str] = (), frames: FramesConfig | None = None
    ) -> Perception:
        """The runtime for a goal's overrides and, when given, the camera → base transform
        to use instead of the config's (from /tf_static). Cached and cheap."""
        key = (*overrides, *(() if frames is None else (repr(frames),)))
        if not key:
            return self.perception
        if key not in self._derived:
            check_call_overrides(overrides, "overrides")  # a goal never changes paths or frames
            config = override_config(self.perception.config, overrides)
            if frames is not None:
                config = dataclasses.replace(config, frames=frames)
            if len(self._derived) >= _DERIVED_CACHE:
                self._derived.pop(next(iter(self._derived)))
            self._derived[key] = self.perception.derive(config)
        return self._derived[key]

    def run(
        self,
        skill: str,
        frame: Frame,
        args: Mapping[str, Any],
        overrides: Sequence[str] = (),
        timings: RunContext | None = None,
        frames: FramesConfig | None = None,
    ) -> Outcome:
        """Run ``skill`` on ``frame``; every error comes back as a structured failure.

        Bad arguments or overrides: INVALID_INPUT; a backend that cannot run: its
        code (BACKEND_UNAVAILABLE / BACKEND_ERROR); a cancel: CANCELLED. A bug is
        logged with its traceback and returned as BACKEND_ERROR.
        """
        timings = timings or RunContext()
        with self.lock:
            try:
                perception = self.perception_for(overrides, frames)
                return run_skill(skill, perception, frame, args, timings)
            except VlaskillsError as exc:  # InputError, ConfigError, BackendError, Cancelled
                if exc.code is not FailureCode.CANCELLED:
                    log.warning("%s failed: %s", skill, exc.message)
                return exc.to_failure()
            except Exception as exc:  # a bug: logged with its traceback, reported, never silent
                log.exception("internal error in %s", skill)
                return BackendError(
                    f"internal error: {type(exc).__name__}: {exc}",
                    hints=("report it with the node's log",),
                ).to_failure()

    def detect(self, frame: Frame) -> Detections | SkillFailure:
        """Every detection above the score threshold, after NMS (continuous mode, no query)."""
        with self.lock:
            perception = self.perception
            config = perception.config.detection
            try:
                raw = perception.detector.detect(frame.rgb)
            except VlaskillsError as exc:
                return exc.to_failure()
            return select(raw, config.score_threshold, config.nms_iou, config.max_detections)
