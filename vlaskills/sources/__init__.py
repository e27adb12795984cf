"""Where frames come from: files, a directory replayed as a camera, a ROS 2 bag, topics.

Every source gives a :class:`vlaskills.types.Frame` that says what it is:
``stamp_ns`` (capture time, integer nanoseconds since the epoch) and ``source``
(``"<origin>:<which>"``: ``"file:<path as passed>"``, ``"<camera>:<index> (<file
or topic>)"``, ``"ros:<n> (<topic>)"`` on the node). Modules, one concept each:

- :mod:`.protocol` — :class:`FrameSource` (a camera: ``latest()``, ``describe()``)
  and :func:`frame_ref`, a frame's identity as JSON;
- :mod:`.files` — image, depth and intrinsics files → Frame (``load_frame``);
- :mod:`.directory` — :class:`DirectoryCamera`, a directory of images as a camera;
- :mod:`.sync` — :class:`ApproximateSync`, the one colour/depth pairing policy
  (header stamps within a max skew), for live topics and bags alike;
- :mod:`.bags` — :class:`BagReader`, the one ROS 2 bag reader (MCP bag cameras and
  ``vlaskills replay``); :mod:`.bag_camera` — :class:`BagCamera`, a bag as a camera;
- :mod:`.conversions` — sensor_msgs Image / CameraInfo ⇄ numpy (no rclpy to read).

The MCP face (:mod:`vlaskills.mcp.sources`) adds file confinement on top; the ROS
face (:mod:`vlaskills.ros.inputs`) subscribes. Importing this package imports
neither rclpy nor rosbags nor OpenCV.
"""

from .bag_camera import BagCamera
from .bags import BagReader, is_bag
from .directory import DirectoryCamera
from .files import load_frame, parse_intrinsics, read_depth, read_image
from .protocol import FrameSource, frame_ref
from .sync import ApproximateSync

__all__ = [
    "ApproximateSync",
    "BagCamera",
    "BagReader",
    "DirectoryCamera",
    "FrameSource",
    "frame_ref",
    "is_bag",
    "load_frame",
    "parse_intrinsics",
    "read_depth",
    "read_image",
]
