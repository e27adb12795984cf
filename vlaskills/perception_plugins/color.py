"""``color`` verifier: names the colour of an object's surface in CIE Lab.

Each pixel gets a basic colour term from its Lab lightness L*, chroma C* and
hue angle h (a perceptual space: equal steps look alike): low chroma is
white, gray or black by lightness; otherwise the hue picks red, orange,
yellow, green, blue, purple or pink, and dark orange-yellow hues are brown.
Dark red (maroon, h ≈ 38°) stays red; brown sits at h ≈ 50–90° and L* < 55.

Only the mask's silhouette band is read (``surface_band`` of the mask's size):
a person names a cup by its outside, not by the coffee in it. Specular
highlights (very bright, colourless) and deep shadows are ignored unless
they are most of the object, so a white or black object stays white or black.
A prompt's probability is the share of pixels of its colour, smoothed and
normalised over all prompts: verification is contrastive by construction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..failures import BackendError, FailureCode
from ..hints import Hint
from ..hookspecs import hookimpl
from ..models import ModelStore
from ..perception.colour_terms import BASIC_COLOURS, colour_words
from ..types import Frame

COLOUR_NAMES = BASIC_COLOURS

# hue boundaries in degrees of the Lab hue angle atan2(b*, a*)
_HUES = (
    (47.0, "red"),
    (75.0, "orange"),
    (105.0, "yellow"),
    (200.0, "green"),
    (315.0, "blue"),  # sRGB primary blue sits at h ≈ 306°
    (333.0, "purple"),  # purple (128, 0, 128), magenta and orchid ≈ 328°
    (358.0, "pink"),  # hot pink ≈ 350°, deep pink ≈ 356°; pale reds become pink, below
    (360.0, "red"),
)


@dataclass(frozen=True)
class ColorVerifierParams:
    achromatic_chroma: float = 12.0  # C* below this is white, gray or black
    white_lightness: float = 80.0  # achromatic L* above this is white
    black_lightness: float = 20.0  # achromatic L* below this is black
    brown_lightness: float = 55.0  # orange/yellow hues darker than this are brown
    pink_lightness: float = 70.0  # red hues lighter than this (and not vivid) are pink
    highlight_lightness: float = 92.0  # L* above this with chroma < 10 is a specular highlight
    shadow_lightness: float = 8.0  # L* below this is deep shadow
    surface_band: float = 0.1  # silhouette band width, as a fraction of sqrt(mask area); 0: all
    smoothing: float = 0.02  # added to every prompt's pixel share before normalising


def name_colours(rgb_pixels: np.ndarray, params: ColorVerifierParams) -> np.ndarray:
    """(N, 3) uint8 RGB → (N,) indices into COLOUR_NAMES; -1 for glare and shadow."""
    import cv2

    lab = cv2.cvtColor(rgb_pixels.reshape(-1, 1, 3), cv2.COLOR_RGB2LAB).reshape(-1, 3)
    lightness = lab[:, 0].astype(np.float32) * (100 / 255)
    a = lab[:, 1].astype(np.float32) - 128
    b = lab[:, 2].astype(np.float32) - 128
    chroma = np.hypot(a, b)
    hue = np.degrees(np.arctan2(b, a)) % 360
    index = {name: i for i, name in enumerate(COLOUR_NAMES)}
    bounds = np.array([h for h, _ in _HUES])
    names = np.array([index[n] for _, n in _HUES])
    out = names[np.searchsorted(bounds, hue, side="right").clip(0, len(bounds) - 1)]
    dark_warm = (hue >= 47) & (hue < 90) & (lightness < params.brown_lightness)
    out = np.where(dark_warm, index["brown"], out)
    pale_red = (out == index["red"]) & (lightness > params.pink_lightness) & (chroma < 45)
    out = np.where(pale_red, index["pink"], out)
    achromatic = chroma < params.achromatic_chroma
    grey = np.where(
        lightness > params.white_lightness,
        index["white"],
        np.where(lightness < params.black_lightness, index["black"], index["gray"]),
    )
    out = np.where(achromatic, grey, out)
    glare = (lightness > params.highlight_lightness) & (chroma < 10)
    shadow = lightness < params.shadow_lightness
    unusable = glare | shadow
    if unusable.mean() < 0.5:  # mostly glare or shadow: then that *is* its colour
        out = np.where(unusable, -1, out)
    return out


def colour_shares(rgb_pixels: np.ndarray, params: ColorVerifierParams) -> dict[str, float]:
    """(N, 3) uint8 RGB pixels → share of each colour name (sums to 1 over usable pixels)."""
    named = name_colours(rgb_pixels, params)
    counts = np.bincount(named[named >= 0], minlength=len(COLOUR_NAMES)).astype(np.float64)
    return dict(zip(COLOUR_NAMES, counts / max(counts.sum(), 1.0), strict=True))


def surface_pixels(rgb: np.ndarray, mask: np.ndarray, band: float) -> np.ndarray:
    """The mask's pixels within ``band * sqrt(area)`` of its outline (all if band is 0)."""
    import cv2

    area = int(mask.sum())
    width = int(band * np.sqrt(area))
    if width < 2 or area == 0:
        return rgb[mask]
    kernel = np.ones((width, width), np.uint8)
    inner = cv2.erode(mask.astype(np.uint8), kernel) > 0
    ring = mask & ~inner
    return rgb[ring] if ring.any() else rgb[mask]


class ColorVerifier:
    def __init__(self, params: ColorVerifierParams, models: ModelStore | None = None) -> None:
        self.params = params

    def load(self) -> None:
        pass

    def score(
        self, frame: Frame, xyxy: np.ndarray, mask: np.ndarray | None, prompts: Sequence[str]
    ) -> np.ndarray:
        words = [colour_words(p) for p in prompts]
        if not prompts or any(not w for w in words):
            plain = next((p for p, w in zip(prompts, words, strict=True) if not w), "")
            error = BackendError(
                f"the color verifier can only check colours; '{plain}' names none",
                hints=[
                    Hint.enable_backend(
                        "verifier",
                        "clip_onnx",
                        "enable the clip_onnx verifier to check other attributes",
                    ),
                ],
            )
            error.code = FailureCode.BACKEND_UNAVAILABLE
            raise error
        if mask is None:
            x1, y1, x2, y2 = (round(v) for v in np.asarray(xyxy).ravel()[:4])
            pixels = frame.rgb[max(y1, 0) : y2, max(x1, 0) : x2].reshape(-1, 3)
        else:
            pixels = surface_pixels(frame.rgb, mask, self.params.surface_band)
        if len(pixels) == 0:
            return np.full(len(prompts), 1.0 / len(prompts))
        shares = colour_shares(pixels, self.params)
        raw = np.array([sum(shares[w] for w in ws) for ws in words]) + self.params.smoothing
        return np.asarray(raw / raw.sum(), dtype=np.float64)


@hookimpl
def register_verifiers(register: Any) -> None:
    register(
        "color",
        ColorVerifier,
        params=ColorVerifierParams,
        description="colour naming over the mask in CIE Lab (colour attributes only)",
    )
