"""``color`` verifier: names the colour of the object's pixels in CIE Lab.

Each pixel of the mask takes the name of its nearest colour prototype in Lab
(a perceptual space, so distances mean similar-looking). Specular highlights
(very bright, colourless) and deep shadows are ignored unless they are most of
the object — a white or black object stays white or black. A prompt's
probability is the share of pixels that carry its colour word, smoothed and
normalised over all prompts, so verification is contrastive by construction.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..failures import BackendError, FailureCode
from ..hookspecs import hookimpl
from ..models import ModelStore
from ..types import Frame

# CIE L*a*b* prototypes (D65) of the basic colour terms
COLOUR_PROTOTYPES: dict[str, tuple[float, float, float]] = {
    "red": (45.0, 65.0, 45.0),
    "orange": (65.0, 40.0, 70.0),
    "yellow": (88.0, -5.0, 80.0),
    "green": (55.0, -50.0, 40.0),
    "blue": (40.0, 15.0, -55.0),
    "purple": (35.0, 45.0, -40.0),
    "pink": (75.0, 35.0, 5.0),
    "brown": (38.0, 18.0, 30.0),
    "white": (95.0, 0.0, 0.0),
    "gray": (60.0, 0.0, 0.0),
    "black": (12.0, 0.0, 0.0),
}
_ALIASES = {"grey": "gray", "violet": "purple", "cyan": "blue", "beige": "brown"}


@dataclass(frozen=True)
class ColorVerifierParams:
    highlight_lightness: float = 92.0  # L* above this with chroma < 10 is a specular highlight
    shadow_lightness: float = 10.0  # L* below this is shadow
    smoothing: float = 0.02  # added to every prompt's pixel share before normalising


def colour_words(prompt: str) -> list[str]:
    """The basic colour terms in ``prompt`` (aliases resolved)."""
    words = re.findall(r"[a-z]+", prompt.lower())
    return [w2 for w in words if (w2 := _ALIASES.get(w, w)) in COLOUR_PROTOTYPES]


def colour_shares(rgb_pixels: np.ndarray, params: ColorVerifierParams) -> dict[str, float]:
    """(N, 3) uint8 RGB pixels → share of each colour name (sums to 1)."""
    import cv2

    lab = cv2.cvtColor(rgb_pixels.reshape(-1, 1, 3), cv2.COLOR_RGB2LAB).reshape(-1, 3)
    lab = lab.astype(np.float32) * np.array([100 / 255, 1, 1], np.float32) - [0, 128, 128]
    chroma = np.hypot(lab[:, 1], lab[:, 2])
    glare = (lab[:, 0] > params.highlight_lightness) & (chroma < 10)
    shadow = lab[:, 0] < params.shadow_lightness
    usable = ~(glare | shadow)
    if usable.mean() >= 0.5:
        lab = lab[usable]
    names = list(COLOUR_PROTOTYPES)
    protos = np.array([COLOUR_PROTOTYPES[n] for n in names], np.float32)
    nearest = np.argmin(((lab[:, None, :] - protos[None]) ** 2).sum(axis=2), axis=1)
    counts = np.bincount(nearest, minlength=len(names)).astype(np.float64)
    return dict(zip(names, counts / max(counts.sum(), 1.0), strict=True))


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
            plain = [p for p, w in zip(prompts, words, strict=True) if not w]
            error = BackendError(
                f"the color verifier can only check colours; no colour word in {plain}",
                hints=["enable the clip_onnx verifier to check other attributes"],
            )
            error.code = FailureCode.BACKEND_UNAVAILABLE
            raise error
        if mask is None:
            x1, y1, x2, y2 = (round(v) for v in np.asarray(xyxy).ravel()[:4])
            pixels = frame.rgb[max(y1, 0) : y2, max(x1, 0) : x2].reshape(-1, 3)
        else:
            pixels = frame.rgb[mask]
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
