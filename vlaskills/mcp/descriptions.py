"""What each MCP tool says to an LLM planner: when to call it, what comes back, what to do
when it fails.

Written for a model choosing among tools with nothing but this text: which tool for
which query (a noun → ``find_object``; attributes, relations, ordinals, superlatives →
``ground_query``), units and frames (pixels ``x1, y1, x2, y2``; poses in metres with
quaternions ``x, y, z, w`` in the camera optical frame, REP-103: x right, y down,
z forward — or in the base frame when one is configured), the failure codes the tool
itself returns with the next step for each, and where the detector's full vocabulary
is (``capabilities``: never repeated in every tool). The codes any tool may return
(STALE_INPUT, TIMEOUT, BACKEND_*, CANCELLED) are said once, in the server's
instructions and in each tool's ``failure`` output description.

Every tool listing, these texts and the output schemas included, stays within the
token budget of :data:`vlaskills.mcp.tools.LISTING_TOKEN_BUDGET` (checked from a real
server's ``tools/list``).
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["EXAMPLE_LABELS", "tool_texts", "vocabulary_phrase"]

# labels a planner on a manipulator asks for most; shown (when the detector knows them)
# as examples of the closed vocabulary, the full list staying in capabilities
EXAMPLE_LABELS = ("cup", "bottle", "bowl", "box", "book", "laptop", "chair", "person")
_MAX_EXAMPLES = 5

OPTICAL_FRAME = "camera optical frame (REP-103: x right, y down, z forward)"


def vocabulary_phrase(labels: Sequence[str] | None) -> str:
    """ "Labels: 89 (e.g. cup, bottle, bowl, box, book; all: capabilities)" or the open
    vocabulary's phrase; ``labels`` None: an open-vocabulary detector."""
    if labels is None:
        return "Open vocabulary: name any object."
    known = set(labels)
    examples = [label for label in EXAMPLE_LABELS if label in known][:_MAX_EXAMPLES]
    examples += [label for label in labels if label not in examples][
        : _MAX_EXAMPLES - len(examples)
    ]
    return (
        f"Detector knows {len(labels)} labels (e.g. {', '.join(examples)}; "
        "all: capabilities); other words map to them (mug→cup)."
    )


def tool_texts(labels: Sequence[str] | None = (), base_frame: str = "") -> dict[str, str]:
    """The descriptions for a server whose detector knows ``labels`` (None: open
    vocabulary; an empty tuple: not known yet) and whose poses also come in
    ``base_frame`` (empty: the camera frame only)."""
    vocabulary = vocabulary_phrase(labels) if labels != () else "Labels: see capabilities."
    in_base = f"; *_in_base: in {base_frame}" if base_frame else ""
    tf = ", TF_UNAVAILABLE (image older than the transforms: call again)" if base_frame else ""
    return {
        "find_object": (
            "Find one object named by a noun ('mug', 'red cup'): box px [x1,y1,x2,y2], "
            f"score, mask; with depth its pose (m, xyzw, {OPTICAL_FRAME}{in_base}). "
            f"{vocabulary} Relations, ordinals, superlatives ('cup left of the plate', "
            "'largest box'): use ground_query. Fails: NOT_FOUND (evidence.candidates: what "
            "was seen), AMBIGUOUS (several: add a detail), LOW_CONFIDENCE (verify_object it)."
        ),
        "ground_query": (
            "Pick one object by attributes, relations, ordinals or superlatives ('red cup "
            "left of the bottle', 'largest bowl'); result.grounding says how. A plain noun: "
            "find_object. Fails: NOT_FOUND (noun or reference not seen), AMBIGUOUS (several "
            "remain: be more specific)."
        ),
        "localize_pose": (
            "6D pose of an object from depth: position, orientation (xyzw), extents m, in "
            f"the camera optical frame{in_base}. Fails: NO_DEPTH/NO_CAMERA_INFO (give depth "
            f"+ intrinsics), DEPTH_INVALID (move the camera), OUT_OF_RANGE, NOT_FOUND{tf}."
        ),
        "verify_object": (
            "Check an object against a description ('red cup', 'open box'): passed, "
            "probability, margin. Object: box px, else found by the description's noun. "
            "Use after LOW_CONFIDENCE or before acting. Fails: VERIFICATION_FAILED (it "
            "is not: see evidence.scores), NOT_FOUND, BACKEND_UNAVAILABLE (see hints)."
        ),
        "propose_grasp": (
            "Parallel-gripper grasp of an object: grasp, pre_grasp poses, approach, width "
            f"m (camera optical frame{in_base}). Fails: GRASP_INFEASIBLE (too wide, or "
            f"blocked: evidence.obstacles), OUT_OF_RANGE, NO_DEPTH, NOT_FOUND{tf}."
        ),
        "run_tree": (
            "Run a behaviour tree of skills (find, verify, localize, grasp) on one frame; "
            "result.outputs per step."
        ),
        "capabilities": (
            "The detector's full vocabulary, backends, cameras, trees, latency, licences. "
            "Call first to learn what can be named."
        ),
    }
