"""vlaskills: perception skills for robots driven by LLM task planners.

Find objects by description, segment them, estimate their 6D pose from depth
and say precisely why when that is not possible. Backends are pluggy plugins
by role (see :mod:`vlaskills.hookspecs`); skills are plain functions.
"""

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
from .hookspecs import hookimpl
from .runtime import Perception
from .types import CameraIntrinsics, Detections, Frame, Pose6D, TextMatch

__all__ = [
    "BackendError",
    "CameraIntrinsics",
    "Config",
    "ConfigError",
    "Detections",
    "Detector",
    "FailureCode",
    "Frame",
    "InputError",
    "ModelMissingError",
    "Perception",
    "Pose6D",
    "Role",
    "Segmenter",
    "SkillFailure",
    "TextMatch",
    "TextMatcher",
    "Verifier",
    "VlaskillsError",
    "__version__",
    "hookimpl",
    "load_config",
]
