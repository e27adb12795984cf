"""Per-call overrides: the one list of config keys a caller may change for one call.

A call's ``set`` (MCP), a ROS goal's ``overrides`` and a tree leaf's
``overrides`` change the config for that call only. They may relax or tighten
thresholds and pick which *registered* backend plays a role, as the failure
hints suggest (``detection.score_threshold=0.2``, ``segmenter.backend=grabcut``).
They may never point at files or change the robot: model paths and a backend's
own parameters (``detector.mobilenet_ssd.model``, ``threads``, ``providers``),
``model_cache`` and ``frames.*`` stay what the operator configured (the config
file, the command line's ``--set``, the ROS node's parameters).

Values are then range-checked by the config sections like any other override.
"""

from __future__ import annotations

from collections.abc import Iterable

from .failures import ConfigError

__all__ = ["PER_CALL_PREFIXES", "PER_CALL_ROLES", "check_call_override", "check_call_overrides"]

# sections whose every key is a threshold or a choice of method, never a path or the robot
PER_CALL_PREFIXES = (
    "detection.",
    "segmentation.",
    "pose.",
    "verification.",
    "grounding.",
    "grasp.",
)
# roles whose backend (a registered name, checked by the registry) may be switched per call
PER_CALL_ROLES = ("detector", "segmenter", "verifier", "text_matcher")
MAX_KEY_CHARS = 80  # a refused key is echoed at most this long


def allowed_text() -> str:
    """The allow-list in words, for error messages."""
    return f"{', '.join(p + '*' for p in PER_CALL_PREFIXES)}, <role>.backend"


def check_call_override(item: str, what: str = "override") -> None:
    """Refuse ``item`` (``key=value``) unless its key may change per call (ConfigError)."""
    if not isinstance(item, str):
        raise ConfigError(f"{what}: expected a 'key=value' string, got {type(item).__name__}")
    key = item.partition("=")[0].strip()
    shown = key if len(key) <= MAX_KEY_CHARS else f"{key[:MAX_KEY_CHARS]}..."
    if "=" not in item:
        raise ConfigError(f"{what}: expected key=value, got {shown!r}")
    role, _, rest = key.partition(".")
    if key.startswith(PER_CALL_PREFIXES) and len(key) > len(role) + 1:
        return
    if role in PER_CALL_ROLES and rest == "backend":
        return
    raise ConfigError(f"{what}: '{shown}' cannot be changed per call; allowed: {allowed_text()}")


def check_call_overrides(items: Iterable[str], what: str = "override") -> None:
    for item in items:
        check_call_override(item, what)
