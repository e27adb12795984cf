"""A third-party plugin as a user would write one: a tiny real colour-blob detector.

Installed into tests through a real ``*.dist-info/entry_points.txt``, so the
``vlaskills`` entry-point group is exercised exactly as pip would set it up.
"""

from dataclasses import dataclass

import numpy as np

from vlaskills import Detections, hookimpl
from vlaskills.model_sources import ModelSpec, PackageSource, zip_extractor

# the plugin's own model entry: `vlaskills models list|pull` sees it beside the built-ins
# (a colour lookup table the detector could load; pinned like any model, never pulled here)
RED_LUT = ModelSpec(
    name="acme_red_lut",
    description="ACME red-pixel lookup table (acme_vision plugin)",
    license="MIT",
    source=PackageSource("pypi", "acme-red-lut", "1.2.3", "0" * 64),
    files={"red_lut.npy": "1" * 64},
    extract=zip_extractor({"acme_red_lut/red_lut.npy": "red_lut.npy"}),
)


@dataclass(frozen=True)
class RedBlobParams:
    min_red: int = 120  # R channel floor
    dominance: int = 40  # R must exceed G and B by this much


class RedBlobDetector:
    vocabulary = ("red blob",)

    def __init__(self, params, models):
        self.params = params

    def load(self):
        pass

    def detect(self, rgb, *, prompts=None, timings=None):
        r, g, b = (rgb[..., i].astype(int) for i in range(3))
        p = self.params
        mask = (r > p.min_red) & (r - g > p.dominance) & (r - b > p.dominance)
        if not mask.any():
            return Detections.empty()
        v, u = np.nonzero(mask)
        box = [[u.min(), v.min(), u.max() + 1, v.max() + 1]]
        return Detections(np.array(box), np.array([float(mask.mean()) ** 0.1]), ("red blob",))


@hookimpl
def register_models(register):
    register(RED_LUT)


@hookimpl
def register_detectors(register):
    register(
        "red_blob",
        RedBlobDetector,
        params=RedBlobParams,
        models=("acme_red_lut",),
        description="red pixels' bounding box",
    )
