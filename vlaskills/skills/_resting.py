"""Grounding "on the table", "on the bottom shelf" against the surfaces objects rest on.

With depth, "on" a support noun (:data:`~vlaskills.perception.query_parser.SUPPORT_NOUNS`)
is not a 2D box relation to a detected table: each candidate's support is the
horizontal surface just below its lowest points
(:mod:`vlaskills.perception.resting`), shelf levels are ordered by height along the
scene's up, and the step names the surface and its height. A shelf board seen
edge-on may not be found as a surface: its objects rest on their own base level,
grouped with the others at that height.
"""

from __future__ import annotations

from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..perception.resting import RestingParams, pick_level, resting_on, scene_supports
from ..types import Frame
from .results import FoundObject

__all__ = ["on_support"]

_FLAT_SUPPORTS = {"table", "counter", "desk", "floor", "ground", "worktop"}  # found surfaces


def on_support(
    frame: Frame,
    candidates: list[FoundObject],
    noun: str,
    support: tuple[str, str | None],
    steps: list[str],
) -> list[FoundObject] | SkillFailure | None:
    """The candidates resting on the support (``support``: its noun and the level asked
    for), the step appended to ``steps``; NOT_FOUND when none does; None when the
    frame shows no horizontal surface to measure heights against."""
    word, level = support
    surfaces, up = scene_supports(frame)
    if up is None:
        return None
    params = RestingParams()
    restings = resting_on(frame, [c.mask for c in candidates], surfaces, up, params)
    # a table or floor is found as a surface; a shelf board may be too narrow to be
    eligible = [
        i
        for i, r in enumerate(restings)
        if r.height_m is not None and (r.kind == "surface" or word not in _FLAT_SUPPORTS)
    ]
    sub = [restings[i] for i in eligible]
    chosen = [eligible[i] for i in pick_level(sub, level, params.level_tol_m)]
    where = f"on the {level + ' ' if level else ''}{word}"

    def describe(i: int) -> str:
        r = restings[i]
        on = f"surface {r.surface}" if r.surface is not None else "its own base level"
        return f"{candidates[i].label} at {r.height_m:+.3f} m along up ({on})"

    if not chosen:
        evidence = {
            "candidates": [
                {
                    **c.evidence(),
                    "rests_on": {
                        "surface": r.surface,
                        "height_m": r.height_m,
                        "kind": r.kind,
                    },
                }
                for c, r in zip(candidates, restings, strict=True)
            ]
        }
        return SkillFailure(
            FailureCode.NOT_FOUND,
            f"no {noun} rests {where}",
            evidence,
            hints=(
                Hint.change_query(
                    noun,
                    f"no {noun} is {where}: drop the place only if another {noun} will do",
                    substitute=True,
                ),
            ),
        )
    steps.append(
        f"{where} (resting height, from depth): kept {len(chosen)} of {len(candidates)}: "
        + "; ".join(describe(i) for i in chosen)
    )
    return [candidates[i] for i in chosen]
