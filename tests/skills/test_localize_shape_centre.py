"""localize_pose reports the solid's centre for cylinders, spheres and boxes (by label).

Generated scenes (tabletop and shelf, realistic depth noise: 2.5 mm at 1 m, holes,
flying pixels), each object's labelled mask as the target, through ``localize_pose``
itself with the scene's camera pose configured (so up is known). Measured against
the *true* centre of the solid, not the visible-surface centroid.
"""

from __future__ import annotations

import numpy as np
import pytest

from vlaskills.config import override_config
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.jsonio import outcome_to_json
from vlaskills.perception.geometry import estimate_pose
from vlaskills.runtime import Perception
from vlaskills.skills.localize_pose import Localization, localize_pose, solid_of
from vlaskills.skills.results import FoundObject

MAX_OCCLUSION = 0.3


def _target(obj, label=None):
    return FoundObject(obj.bbox, 1.0, label or obj.label, obj.label, obj.mask, "truth")


@pytest.fixture(scope="module")
def scenes(perception: Perception):
    """(EvalFrame, its runtime with the scene's camera pose) for 10 generated scenes."""
    out = []
    for layout in ("tabletop", "shelf"):
        for seed in range(5):
            spec = SceneSpec(layout, seed, "medium", noise=("realistic",), queries=0)
            (case,) = generate_scene(spec)
            runtime = perception.derive(override_config(perception.config, case.overrides))
            out.append((case, runtime))
    return out


@pytest.fixture(scope="module")
def errors(scenes):
    """shape → [(error of localize_pose's position, error of the surface centroid)] in mm."""
    out: dict[str, list[tuple[float, float]]] = {}
    for case, runtime in scenes:
        for obj in case.objects:
            if (obj.occlusion or 0.0) > MAX_OCCLUSION:
                continue
            located = localize_pose(runtime, case.frame, _target(obj))
            assert isinstance(located, Localization), located
            pose, truth = located.pose, obj.pose
            assert pose.centre is not None
            error = np.linalg.norm(np.subtract(pose.position, truth.position)) * 1000
            surface = np.linalg.norm(np.subtract(pose.centre.surface_centroid, truth.position))
            out.setdefault(truth.shape, []).append((float(error), float(surface * 1000)))
    return out


@pytest.mark.parametrize("shape", ["cylinder", "sphere"])
def test_cylinders_and_spheres_are_placed_at_their_true_centre(errors, shape):
    pairs = np.array(errors[shape])
    centre, surface = np.median(pairs[:, 0]), np.median(pairs[:, 1])
    print(f"{shape}: {len(pairs)} objects, median {centre:.1f} mm (surface centroid {surface:.1f})")
    assert len(pairs) >= 5
    assert centre <= 5.0
    assert surface > 20.0  # the visible surface lies ~3 cm in front: the fit is what moved


def test_boxes_are_placed_at_the_cuboid_centre(errors):
    pairs = np.array(errors["box"])
    print(f"box: {len(pairs)} objects, median {np.median(pairs[:, 0]):.1f} mm "
          f"(surface centroid {np.median(pairs[:, 1]):.1f})")  # fmt: skip
    assert np.median(pairs[:, 0]) < 0.5 * np.median(pairs[:, 1])


def test_the_pose_says_which_centre_and_keeps_the_surface_centroid(scenes):
    case, runtime = scenes[0]
    obj = next(o for o in case.objects if o.pose.shape == "cylinder")
    located = localize_pose(runtime, case.frame, _target(obj))
    assert isinstance(located, Localization)
    centre = located.pose.centre
    surface = estimate_pose(case.frame, obj.mask, runtime.config.pose)
    assert centre.method == "cylinder_axis" and centre.source == "label"
    assert centre.surface_centroid == pytest.approx(surface.position)
    assert 0.02 < centre.radius < 0.06 and centre.share >= 0.6 and not centre.fallback
    out = outcome_to_json(located)
    assert out["pose"]["centre"] == "cylinder_axis"
    assert out["pose"]["surface_centroid"] == pytest.approx(list(surface.position), abs=1e-4)
    assert out["pose"]["centre_fit"]["shape"] == "cylinder"
    # in the base frame, the kept surface centroid moved with the pose
    in_base = located.pose_in_base
    assert in_base is not None and in_base.centre is not None
    gap = np.subtract(located.pose.position, centre.surface_centroid)
    gap_base = np.subtract(in_base.position, in_base.centre.surface_centroid)
    assert np.linalg.norm(gap_base) == pytest.approx(np.linalg.norm(gap), abs=1e-6)


def test_a_fit_that_does_not_hold_falls_back_to_the_surface_centroid(scenes):
    """A box called a cup: no cylinder explains a flat-faced solid; the pose says so."""
    case, runtime = next((c, r) for c, r in scenes if any(o.pose.shape == "box" for o in c.objects))
    box = next(o for o in case.objects if o.pose.shape == "box")
    located = localize_pose(runtime, case.frame, _target(box, label="cup"))
    assert isinstance(located, Localization)
    centre = located.pose.centre
    assert centre.method == "surface_centroid" and centre.shape == "cylinder"
    assert centre.fallback
    assert located.pose.position == pytest.approx(centre.surface_centroid)
    assert outcome_to_json(located)["pose"]["centre_fit"]["fallback"] == centre.fallback


@pytest.mark.parametrize(
    ("label", "solid"),
    [
        ("cup", "cylinder"),
        ("Mug", "cylinder"),
        ("Coffee cup", "cylinder"),
        ("bottle", "cylinder"),
        ("can", "cylinder"),
        ("cylinder", "cylinder"),
        ("vase", "cylinder"),
        ("sports ball", "sphere"),
        ("apple", "sphere"),
        ("orange", "sphere"),
        ("sphere", "sphere"),
        ("Box", "box"),
        ("book", "box"),
        ("object", ""),
        ("given box", ""),
        ("person", ""),
        ("banana", ""),
    ],
)
def test_the_solid_comes_from_the_label_mapping(perception, label, solid):
    assert solid_of(perception, label) == solid


def test_a_label_without_a_solid_keeps_the_surface_centroid(scenes):
    case, runtime = scenes[0]
    obj = next(o for o in case.objects if o.pose.shape == "cylinder")
    located = localize_pose(runtime, case.frame, _target(obj, label="person"))
    assert isinstance(located, Localization)
    assert located.pose.centre.method == "surface_centroid" and not located.pose.centre.shape
    assert "centre_fit" in outcome_to_json(located)["pose"]
