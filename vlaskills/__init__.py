"""vlaskills: perception skills for robots driven by LLM task planners.

Find objects by description, segment them, estimate their 6D pose from depth
and say precisely why when that is not possible. Backends are pluggy plugins
by role (see :mod:`vlaskills.hookspecs`); skills are plain functions::

    from vlaskills import Perception, SkillFailure, find_object, load_frame

    perception = Perception.from_config()          # config/default.yaml
    frame = load_frame("photo.png", depth="depth.png", intrinsics="615,615,320,240")
    outcome = find_object(perception, frame, "the red mug")
    if isinstance(outcome, SkillFailure):           # an expected miss is data
        print(outcome.code, outcome.message, outcome.hints)

Every skill returns its result or a :class:`SkillFailure`; ``run_skill(name, ...)``
runs one by name with JSON-style arguments, as the MCP and ROS faces do. The
skills and their result types are imported on first use (``import vlaskills``
stays cheap for the command line).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .backends import Detector, Role, Segmenter, TextMatcher, Verifier
from .config import Config, load_config
from .failures import (
    BackendError,
    ConfigError,
    FailureCode,
    InputError,
    ModelMissingError,
    SkillFailure,
    VlaskillsError,
)
from .hints import Hint, HintAction
from .hookspecs import hookimpl
from .runtime import Perception
from .timing import RunContext
from .types import CameraIntrinsics, Detections, Frame, Pose6D, TextMatch

if TYPE_CHECKING:  # resolved on first use by __getattr__ below
    from .skills.find_object import find_object
    from .skills.ground_query import ground_query
    from .skills.localize_pose import Localization, localize_pose
    from .skills.propose_grasp import Grasp, propose_grasp
    from .skills.registry import SKILLS, GraspPlan, VerifiedObject, run_skill
    from .skills.results import FindResult, FoundObject, Grounding
    from .skills.verify_object import Verification, verify_object
    from .sources.files import load_frame

# name → the module that defines it, imported on first access
_LAZY = {
    "load_frame": "vlaskills.sources.files",
    "find_object": "vlaskills.skills.find_object",
    "ground_query": "vlaskills.skills.ground_query",
    "localize_pose": "vlaskills.skills.localize_pose",
    "Localization": "vlaskills.skills.localize_pose",
    "propose_grasp": "vlaskills.skills.propose_grasp",
    "Grasp": "vlaskills.skills.propose_grasp",
    "verify_object": "vlaskills.skills.verify_object",
    "Verification": "vlaskills.skills.verify_object",
    "run_skill": "vlaskills.skills.registry",
    "SKILLS": "vlaskills.skills.registry",
    "GraspPlan": "vlaskills.skills.registry",
    "VerifiedObject": "vlaskills.skills.registry",
    "FindResult": "vlaskills.skills.results",
    "FoundObject": "vlaskills.skills.results",
    "Grounding": "vlaskills.skills.results",
}

__all__ = [
    "SKILLS",
    "BackendError",
    "CameraIntrinsics",
    "Config",
    "ConfigError",
    "Detections",
    "Detector",
    "FailureCode",
    "FindResult",
    "FoundObject",
    "Frame",
    "Grasp",
    "GraspPlan",
    "Grounding",
    "Hint",
    "HintAction",
    "InputError",
    "Localization",
    "ModelMissingError",
    "Perception",
    "Pose6D",
    "Role",
    "RunContext",
    "Segmenter",
    "SkillFailure",
    "TextMatch",
    "TextMatcher",
    "Verification",
    "VerifiedObject",
    "Verifier",
    "VlaskillsError",
    "__version__",
    "find_object",
    "ground_query",
    "hookimpl",
    "load_config",
    "load_frame",
    "localize_pose",
    "propose_grasp",
    "run_skill",
    "verify_object",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vlaskills' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this hook
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
