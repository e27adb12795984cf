"""The colour namer on named sRGB colours, and its robustness to glare and shadow."""

import numpy as np
import pytest

from vlaskills.perception_plugins.color import (
    COLOUR_NAMES,
    ColorVerifier,
    ColorVerifierParams,
    colour_shares,
    name_colours,
)
from vlaskills.types import Frame

PARAMS = ColorVerifierParams()


@pytest.mark.parametrize(
    ("rgb", "name"),
    [
        ((255, 0, 0), "red"),
        ((128, 0, 0), "red"),
        ((178, 34, 34), "red"),  # firebrick
        ((255, 165, 0), "orange"),
        ((255, 255, 0), "yellow"),
        ((0, 128, 0), "green"),
        ((34, 139, 34), "green"),
        ((0, 0, 255), "blue"),
        ((30, 144, 255), "blue"),
        ((0, 0, 128), "blue"),
        ((128, 0, 128), "purple"),
        ((255, 0, 255), "purple"),
        ((255, 192, 203), "pink"),
        ((255, 105, 180), "pink"),
        ((139, 69, 19), "brown"),
        ((160, 82, 45), "brown"),
        ((255, 255, 255), "white"),
        ((128, 128, 128), "gray"),
        ((0, 0, 0), "black"),
        ((20, 20, 20), "black"),
    ],
)
def test_named_srgb_colours(rgb, name):
    named = name_colours(np.array([rgb], np.uint8), PARAMS)
    assert COLOUR_NAMES[int(named[0])] == name


def _patch(rgb, n=400):
    return np.tile(np.array(rgb, np.uint8), (n, 1))


def test_specular_highlights_and_shadows_do_not_change_the_colour():
    red = _patch((200, 30, 30), 700)
    glare = _patch((255, 255, 255), 200)
    shadow = _patch((5, 3, 3), 100)
    shares = colour_shares(np.vstack([red, glare, shadow]), PARAMS)
    assert shares["red"] == pytest.approx(1.0)
    # a white object is white, even though white pixels look like glare
    assert colour_shares(_patch((250, 250, 250)), PARAMS)["white"] == pytest.approx(1.0)


def test_verifier_is_contrastive_and_reads_the_silhouette():
    rgb = np.zeros((100, 100, 3), np.uint8)
    rgb[20:80, 20:80] = (200, 30, 30)  # a red object ...
    rgb[35:65, 35:65] = (230, 140, 40)  # ... with orange contents
    mask = np.zeros((100, 100), bool)
    mask[20:80, 20:80] = True
    probs = ColorVerifier(PARAMS).score(
        Frame(rgb=rgb), np.array([20, 20, 80, 80]), mask, ["red cup", "orange cup", "blue cup"]
    )
    assert probs.argmax() == 0 and probs.sum() == pytest.approx(1.0)
