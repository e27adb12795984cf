"""rclpy Images from numpy (the node's outputs) read back by the shared converters."""

from __future__ import annotations

import numpy as np
import pytest

from vlaskills.sources.conversions import depth_from_image, rgb_from_image

RNG = np.random.default_rng(7)
RGB = RNG.integers(0, 256, (6, 5, 3), dtype=np.uint8)


def test_rclpy_images_round_trip_through_cdr(rclpy_ready):
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Image

    from vlaskills.sources.conversions import image_from_array

    depth = RNG.random((4, 6)).astype(np.float32)
    for array, encoding, read in (
        (RGB, "rgb8", rgb_from_image),
        (depth, "32FC1", depth_from_image),
    ):
        msg = deserialize_message(serialize_message(image_from_array(array, encoding)), Image)
        assert np.array_equal(read(msg), array)
    with pytest.raises(ValueError, match="expected uint8"):
        image_from_array(depth, "rgb8")
