"""Write the real sample frames that ship with scikit-image to files for the demo.

coffee.png, astronaut.png, chelsea.png, and the Middlebury 2014 motorcycle
frame at its native 741x500 as motorcycle.png + motorcycle_depth.png (16-bit
millimetres, 0 = no depth) + its intrinsics (fx,fy,cx,cy).
"""

import sys
from pathlib import Path

import cv2
import numpy as np
from skimage import data

from vlaskills.samples import middlebury_frame

out = Path(sys.argv[1] if len(sys.argv) > 1 else "build/samples")
out.mkdir(parents=True, exist_ok=True)
for name in ("coffee", "astronaut", "chelsea"):
    cv2.imwrite(str(out / f"{name}.png"), getattr(data, name)()[:, :, ::-1])
frame = middlebury_frame()  # native size: what a camera delivers
assert frame.depth is not None and frame.intrinsics is not None
cv2.imwrite(str(out / "motorcycle.png"), frame.rgb[:, :, ::-1])
cv2.imwrite(str(out / "motorcycle_depth.png"), np.round(frame.depth * 1000).astype(np.uint16))
k = frame.intrinsics
(out / "motorcycle_intrinsics.txt").write_text(f"{k.fx:.3f},{k.fy:.3f},{k.cx:.3f},{k.cy:.3f}\n")
print(f"samples written to {out}")
