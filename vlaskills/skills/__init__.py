"""Skills: plain functions returning a typed result or a SkillFailure."""

from .find_object import FindResult, FoundObject, find_object

__all__ = ["FindResult", "FoundObject", "find_object"]
