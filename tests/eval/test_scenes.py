"""Generated scenes: deterministic, honest ground truth, colours the colour namer agrees with."""

import numpy as np
import pytest

from vlaskills.eval.raycast import Primitive, pixel_rays
from vlaskills.eval.render import Light, Material, render
from vlaskills.eval.scenes import INTRINSICS, PALETTE, SceneSpec, generate_scene
from vlaskills.perception_plugins.color import ColorVerifierParams, colour_shares, surface_pixels
from vlaskills.types import CameraIntrinsics

SMALL = CameraIntrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)  # a quarter of the pixels


def _rot(axis: str, degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


@pytest.fixture(scope="module")
def scenes():
    specs = [SceneSpec("tabletop", 3, "high"), SceneSpec("shelf", 5, "medium")]
    return {s.layout: generate_scene(s) for s in specs}


def test_same_seed_same_frames():
    spec = SceneSpec("tabletop", 11, "low", noise=("none", "realistic"))
    a, b = generate_scene(spec), generate_scene(spec)
    for fa, fb in zip(a, b, strict=True):
        assert np.array_equal(fa.frame.rgb, fb.frame.rgb)
        assert np.array_equal(fa.frame.depth, fb.frame.depth)
        assert fa.queries == fb.queries
    other = generate_scene(SceneSpec("tabletop", 12, "low", noise=("none",)))[0]
    assert not np.array_equal(other.frame.rgb, a[0].frame.rgb)


@pytest.mark.parametrize("layout", ["tabletop", "shelf"])
def test_ground_truth_is_consistent_with_the_rendering(scenes, layout):
    frames = scenes[layout]
    exact = frames[0]  # the "none" preset
    assert exact.tags["noise"] == "none" and len(exact.objects) >= 3
    rays = pixel_rays(INTRINSICS, (0, INTRINSICS.height, 0, INTRINSICS.width))
    union = np.zeros(exact.frame.depth.shape, dtype=int)
    for o in exact.objects:
        union += o.mask
        v, u = np.nonzero(o.mask)
        assert o.bbox == (u.min(), v.min(), u.max() + 1, v.max() + 1)
        points = rays[v, u] * exact.frame.depth[v, u][:, None].astype(np.float64)
        assert np.allclose(points.mean(axis=0), o.pose.visible_centroid, atol=1e-5)
        assert 0.5 <= o.distance <= 1.5
        assert 0.0 <= o.occlusion <= 1.0
        # the visible surface lies in front of the centre, within the object's size
        offset = np.linalg.norm(np.subtract(o.pose.visible_centroid, o.pose.position))
        assert 0 < offset < max(o.pose.dimensions)
    assert union.max() == 1  # masks are disjoint
    for noisy in frames[1:]:
        assert np.array_equal(noisy.frame.rgb, exact.frame.rgb)
        assert noisy.objects is exact.objects and noisy.queries is exact.queries
        assert not np.array_equal(noisy.frame.depth, exact.frame.depth)


def test_high_clutter_hides_some_objects(scenes):
    occlusions = [o.occlusion for o in scenes["tabletop"][0].objects]
    assert max(occlusions) > 0.1


@pytest.mark.parametrize(
    ("shape", "tilt", "distance"),
    [(s, t, d) for s in ("cylinder", "box", "sphere") for t, d in ((10, 0.6), (40, 1.4))],
)
def test_the_colour_namer_names_every_palette_colour_as_labelled(shape, tilt, distance):
    dims = {"cylinder": (0.08, 0.08, 0.11), "box": (0.12, 0.08, 0.1), "sphere": (0.08,) * 3}[shape]
    rotation = _rot("x", -90 - tilt) @ _rot("z", 30)
    params = ColorVerifierParams()
    for name, albedo in PALETTE.items():
        for gloss in (0.0, 0.6):
            prim = Primitive(shape, (0.05, 0.02, distance), rotation, dims)
            image = render(
                [(prim, Material(albedo, gloss))], INTRINSICS, Light(), np.random.default_rng(0)
            )
            pixels = surface_pixels(image.rgb, image.mask(0), params.surface_band)
            shares = colour_shares(pixels, params)
            assert max(shares, key=shares.get) == name, (name, shares)
            assert shares[name] >= 0.5


def test_spec_validation():
    with pytest.raises(ValueError, match="layout"):
        SceneSpec("kitchen")
    with pytest.raises(ValueError, match="clutter"):
        SceneSpec(clutter="extreme")
    with pytest.raises(ValueError, match="noise"):
        SceneSpec(noise=("foggy",))
