"""The sample frames: real pixels from scikit-image's data files, and a clear error without it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from vlaskills.samples import HEIGHT, WIDTH, sample_photo


def test_the_sample_photo_is_the_real_coffee_cup_at_640x480():
    from skimage import data

    photo, source = sample_photo()
    assert photo.rgb.shape == (HEIGHT, WIDTH, 3) and photo.rgb.dtype == np.uint8
    assert photo.depth is None and source == "scikit-image coffee.png"
    # the same picture as the data file, resized: mean colour within a grey level
    assert np.abs(photo.rgb.mean(axis=(0, 1)) - data.coffee().mean(axis=(0, 1))).max() < 1.0


def test_without_scikit_image_the_samples_name_what_to_install():
    code = (
        "import sys; sys.modules['skimage'] = None\n"
        "import vlaskills.samples as s, vlaskills.mcp.capabilities\n"  # importing is fine
        "from vlaskills.failures import BackendError\n"
        "try:\n    s.sample_photo()\nexcept BackendError as exc:\n"
        "    print(exc.message); print(exc.hints[0].args['command'])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "scikit-image is not installed" in out.stdout
    assert "pip install scikit-image" in out.stdout


def test_the_photo_is_read_without_importing_scikit_image():
    # a server's warm-up reads it: skimage.data would bring scipy and imageio in
    code = (
        "import sys, cv2, numpy as np\n"
        "from vlaskills.samples import sample_photo\n"
        "photo, _ = sample_photo()\n"
        "print('skimage' in sys.modules, 'scipy' in sys.modules)\n"
        "from skimage import data\n"
        "want = cv2.resize(data.coffee(), (640, 480), interpolation=cv2.INTER_AREA)\n"
        "print(np.array_equal(photo.rgb, want))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "True"]
