"""Write the real sample frames that ship with scikit-image to files for the demo.

coffee.png, astronaut.png, and the Middlebury 2014 motorcycle frame as
motorcycle.png + motorcycle_depth.png (16-bit millimetres) + its intrinsics.
"""

import sys
from pathlib import Path

import cv2
import numpy as np
from skimage import data

from vlaskills.bench import sample_frame

out = Path(sys.argv[1] if len(sys.argv) > 1 else "build/samples")
out.mkdir(parents=True, exist_ok=True)
for name in ("coffee", "astronaut", "chelsea"):
    cv2.imwrite(str(out / f"{name}.png"), getattr(data, name)()[:, :, ::-1])
frame, _ = sample_frame()
assert frame.depth is not None and frame.intrinsics is not None
cv2.imwrite(str(out / "motorcycle.png"), frame.rgb[:, :, ::-1])
cv2.imwrite(str(out / "motorcycle_depth.png"), np.round(frame.depth * 1000).astype(np.uint16))
k = frame.intrinsics
(out / "motorcycle_intrinsics.txt").write_text(f"{k.fx:.3f},{k.fy:.3f},{k.cx:.3f},{k.cy:.3f}\n")
print(f"samples written to {out}")
