"""Image resizing exactly as the PyTorch originals do it: torchvision on PIL images.

Grounding DINO (bilinear), SAM's ResizeLongestSide (bilinear) and CLIP
(bicubic) resize PIL images, whose filters widen their support when shrinking
(antialiasing). OpenCV's INTER_LINEAR/INTER_CUBIC do not, so the same call
through cv2 gives a visibly different tensor on a downscale. Pillow ships
with scikit-image, a dependency of vlaskills.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pil_resize"]


def pil_resize(rgb: np.ndarray, width: int, height: int, method: str = "bilinear") -> np.ndarray:
    """HxWx3 uint8 → height x width x 3 uint8 with PIL's ``bilinear`` or ``bicubic`` filter."""
    from PIL import Image

    if rgb.shape[0] == height and rgb.shape[1] == width:
        return rgb
    resample = {"bilinear": Image.Resampling.BILINEAR, "bicubic": Image.Resampling.BICUBIC}[method]
    image = Image.fromarray(np.ascontiguousarray(rgb))
    return np.asarray(image.resize((width, height), resample=resample))
