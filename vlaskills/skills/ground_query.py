"""GroundQuery: attributes, spatial relations and selectors pick one object among candidates.

    parse → detect the noun → segment (+ pose with depth) every candidate
    → colour → relation to a reference object → superlative / position /
    ordinal → one target, or AMBIGUOUS with the candidates that remain

The grounding itself is the skills' pipeline step :func:`._grounding.ground`
(find_object hands it the queries with more than a noun); this is its skill.
"""

from __future__ import annotations

from ..failures import SkillFailure
from ..runtime import Perception
from ..timing import RunContext
from ..types import Frame
from ._grounding import ground
from ._pipeline import read_query
from .results import FindResult

__all__ = ["ground_query"]


def ground_query(
    perception: Perception,
    frame: Frame,
    query: str,
    *,
    with_pose: bool = True,
    context: RunContext | None = None,
) -> FindResult | SkillFailure:
    """Resolve ``query`` to one object; the result's ``grounding`` says how."""
    read = read_query(query)
    if isinstance(read, SkillFailure):
        return read
    return ground(perception, frame, read, with_pose, context or RunContext())
