"""The ROS 2 test harness: DDS on the loopback, real processes, nothing left behind.

- Before anything imports rclpy: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, a
  random ``ROS_DOMAIN_ID`` (1..100) for this run, the Fast DDS profile of
  config/fastdds_localhost.xml (shared memory with a large segment, UDP on
  127.0.0.1 only). Child processes inherit them.
- Tests that need rclpy skip when it is not installed (the ``ros`` extra); the
  rest (sync, transforms, conversions, parameters, rosbags) always run.
- At the end: every process a test started is stopped (by its own handle), and the
  Fast DDS shared-memory files this run created and no live process holds are
  removed; the run fails if any of ours remain.
"""

from __future__ import annotations

import os
import random
import warnings
from collections.abc import Iterator
from typing import Any

import pytest

from tests.ros.rosutil import BASE_FRAME, CAMERA_ROTATION, CAMERA_TRANSLATION
from vlaskills.ros.env import localhost_env, remove_shm_zombies, shm_files

if not os.environ.get("ROS_DOMAIN_ID", "").isdigit() or not (
    1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 100
):
    os.environ["ROS_DOMAIN_ID"] = str(random.randint(1, 100))
localhost_env(os.environ)

try:
    import rclpy  # noqa: F401  (no init: a cheap import)

    HAVE_RCLPY = True
except ImportError:
    HAVE_RCLPY = False
if HAVE_RCLPY:
    # rclpy's type support imports lark 0.12 (ros wheels), which imports the deprecated
    # sre_parse; warnings are errors in this suite, so import it once, quietly, here
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import rosidl_generator_py  # noqa: F401


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "ros: ROS 2 (rclpy, DDS on the loopback) or rosbags")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "tests/ros/" in str(item.path).replace(os.sep, "/"):
            item.add_marker(pytest.mark.ros)


@pytest.fixture(scope="session", autouse=True)
def shm_hygiene() -> Iterator[None]:
    """Stop our processes, then remove the shared-memory files this run created that no
    live process holds (a process killed on a timeout leaves them). Files held by live
    processes belong to other runs on the machine and are left alone."""
    before = shm_files()
    yield
    from tests.ros.rosutil import stop_all

    stop_all()
    removed = remove_shm_zombies(shm_files() - before)
    if removed:
        print(f"\nremoved {len(removed)} stale Fast DDS shared-memory files: {removed[:6]}")


@pytest.fixture(scope="session")
def rclpy_ready() -> None:
    if not HAVE_RCLPY:
        pytest.skip("rclpy is not installed (pip install -e '.[ros]')")
    try:
        import vision_msgs.msg  # noqa: F401
        import vlaskills_interfaces.action  # noqa: F401
    except ImportError as exc:
        pytest.fail(f"ROS interfaces not built: run scripts/build_interfaces.sh ({exc})")


@pytest.fixture(scope="session")
def ros_client(rclpy_ready: None) -> Iterator[Any]:
    """An rclpy client node of this test process (its own context, spun in a thread)."""
    from tests.ros.rosutil import RosClient

    client = RosClient()
    yield client
    client.close()


# the standard camera and node of the cross-process tests
NODE = "vlaskills_node"
NODE_CONFIG = (
    "detection.score_threshold=0.15",  # the default detector is weak on the Middlebury frame
    f"frames.base_frame={BASE_FRAME}",
)


@pytest.fixture(scope="session")
def camera(rclpy_ready: None) -> Iterator[Any]:
    """The Middlebury RGB-D frame at 10 Hz (rgb8, 32FC1, CameraInfo) and /tf_static."""
    from tests.ros.rosutil import start_camera

    translation = ",".join(str(v) for v in CAMERA_TRANSLATION)
    rotation = ",".join(str(v) for v in CAMERA_ROTATION)
    proc = start_camera(
        "--rate",
        "10",
        "--base-frame",
        BASE_FRAME,
        f"--translation={translation}",
        f"--rotation={rotation}",
    )
    yield proc
    assert proc.alive(), f"the camera died:\n{proc.log()[-3000:]}"
    proc.stop()


@pytest.fixture(scope="session")
def skill_node(camera: Any, ros_client: Any) -> Iterator[Any]:
    """vlaskills_node on the camera: base frame from /tf_static, continuous at 5 Hz."""
    from tests.ros.rosutil import start_node

    proc = start_node(
        NODE,
        "detection.score_threshold:=0.15",
        f"frames.base_frame:={BASE_FRAME}",
        "frames.tf_static:=true",
        "continuous.max_rate:=5.0",
    )
    from vision_msgs.msg import Detection2DArray

    from tests.ros.rosutil import wait_until

    detections = ros_client.subscribe(Detection2DArray, "/vision/detections")
    try:
        ros_client.wait_for_node_ready(NODE)
        wait_until(lambda: len(detections), 60, "the first detections (camera → node)")
    except AssertionError as exc:
        raise AssertionError(
            f"{exc}; the node's log:\n{proc.log()[-3000:]}\ncamera's:\n{camera.log()[-2000:]}"
        ) from None
    yield proc
    assert proc.alive(), f"the node died:\n{proc.log()[-3000:]}"
    assert proc.stop() == 0, proc.log()[-3000:]


@pytest.fixture(scope="session")
def offline(model_store: Any) -> Any:
    """The offline runtime with the node's config (same thresholds, same base transform)."""
    from vlaskills.config import load_config
    from vlaskills.runtime import Perception

    overrides = [
        *NODE_CONFIG,
        f"frames.camera_translation={list(CAMERA_TRANSLATION)}",
        f"frames.camera_rotation={list(CAMERA_ROTATION)}",
    ]
    return Perception(load_config(None, overrides), models=model_store)
