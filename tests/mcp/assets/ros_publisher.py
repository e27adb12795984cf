"""A camera driver the test drives: publishes the real Middlebury RGB-D frame on command.

Publishers for each camera prefix in argv ("/head /wrist") are made at start (so they
are matched before the first frame); then for each prefix read on stdin it publishes
colour, depth and CameraInfo there with one header stamp (the wall clock now, so every
frame's stamp is later than the last), and answers ``stamp <ns>`` on stdout. Runs with the loopback
DDS environment of its parent (the test sets it).
"""

from __future__ import annotations

import sys
import warnings

with warnings.catch_warnings():  # rclpy's type support imports the deprecated sre_parse
    warnings.simplefilter("ignore", DeprecationWarning)
    import rclpy

from vlaskills.ros.sample_camera import SampleCamera
from vlaskills.samples import sample_frame


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("vlaskills_test_publisher")
    frame = sample_frame()[0]
    cameras = {prefix: SampleCamera(node, frame, prefix) for prefix in sys.argv[1:]}
    print("ready", flush=True)
    for line in sys.stdin:
        prefix = line.strip()
        if prefix not in cameras:
            print(f"unknown prefix {prefix!r}", flush=True)
            continue
        stamp = cameras[prefix].publish()
        print(f"stamp {stamp.sec * 10**9 + stamp.nanosec}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
