"""The repository in a robot team's ROS 2 workspace: a real ``colcon build`` of a copy.

One build per module, about 3.5 CPU-minutes (on this 2-core machine 4.6 min of wall time
at load 5, 11 min at load 15):
``ws/src/vlaskills`` holds what packaging/ros/vlaskills needs (vlaskills/, interfaces/,
config/, packaging/); ``ws/src/robot_msgs/vision_msgs`` is the robot's own vision_msgs (a
marker message and version 9.9.9, so it cannot be mistaken for the bundled copy). The
underlay is this venv (the ros wheels plus what scripts/build_interfaces.sh built into it),
as in the README's commands; ``-DCMAKE_DISABLE_FIND_PACKAGE_tf2_msgs=ON`` makes tf2_msgs
missing, so the same build also proves that the bundled copy is built where none exists.

Checked from a shell that sourced ``install/setup.bash``: vlaskills_interfaces imports from
the install space and its goals serialise through the built type support; the node's
``lib/vlaskills/vlaskills_node`` and the ``vlaskills`` command run ``--help``; config/ is
installed under share/vlaskills and is the installed package's default; the workspace's
vision_msgs is the one imported and indexed, and nothing of the bundled one is built;
tf2_msgs, missing, is built from the bundled definitions into the vlaskills prefix; rebuilt
from that shell with tf2_msgs no longer missing, the venv's is found and the bundled copy
removed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)
COLCON = VENV / "bin" / "colcon"
# what packaging/ros/vlaskills reads from the repository
COPIED = ("vlaskills", "interfaces", "config", "packaging", "examples/launch")
BUILD_TIMEOUT = 1800  # s: a loaded 2-core machine took 4.6 min

ROBOT_VISION_MSGS_XML = """<?xml version="1.0"?>
<package format="3">
  <name>vision_msgs</name>
  <version>9.9.9</version>
  <description>The robot workspace's own vision_msgs (one marker message).</description>
  <maintainer email="robot@example.invalid">robot</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
"""
ROBOT_VISION_MSGS_CMAKE = """cmake_minimum_required(VERSION 3.16)
project(vision_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME} "msg/WorkspaceMarker.msg")
ament_export_dependencies(rosidl_default_runtime)
ament_package()
"""

# run in the sourced workspace: where each package comes from, and a round trip through
# each built type support
PROBE = r"""
import json, vlaskills, vlaskills_interfaces, vision_msgs, tf2_msgs
from vlaskills_interfaces.action import FindObject
from vision_msgs.msg import WorkspaceMarker
from tf2_msgs.msg import TFMessage
from geometry_msgs.msg import TransformStamped
from rclpy.serialization import serialize_message, deserialize_message
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from vlaskills.config import default_config_path
goal = FindObject.Goal(query="the red mug", camera="wrist", timeout=2.5)
back = deserialize_message(serialize_message(goal), FindObject.Goal)
tf = TFMessage(transforms=[TransformStamped(child_frame_id="camera_optical")])
tf.transforms[0].transform.translation.x = 0.25
tf_back = deserialize_message(serialize_message(tf), TFMessage)
modules = (vlaskills, vlaskills_interfaces, vision_msgs, tf2_msgs)
print(json.dumps({
    "files": {m.__name__: m.__file__ for m in modules},
    "prefix": {m.__name__: get_package_prefix(m.__name__) for m in modules},
    "share": get_package_share_directory("vlaskills"),
    "goal": [back.query, back.camera, back.timeout],
    "tf": [tf_back.transforms[0].child_frame_id, tf_back.transforms[0].transform.translation.x],
    "marker": WorkspaceMarker(robot="r1").robot,
    "default_config": str(default_config_path()),
}))
"""


@dataclass(frozen=True)
class Workspace:
    root: Path
    build_s: float
    packages: str  # `colcon list` output
    probe: dict[str, Any]

    @property
    def install(self) -> Path:
        return self.root / "install"

    def log(self, package: str) -> str:
        return (self.root / "log" / "latest_build" / package / "stdout_stderr.log").read_text()

    def sourced(
        self, command: str, timeout: float = 300, cwd: Path | None = None
    ) -> subprocess.CompletedProcess[str]:
        """``command`` in bash after ``source install/setup.bash`` (from outside the ws)."""
        env = _env()
        env["COLCON_HOME"] = str(self.root.parent / "colcon_home")
        return subprocess.run(
            ["bash", "-c", f"source {self.install}/setup.bash && {command}"],
            env=env,
            cwd=cwd or self.root.parent,
            capture_output=True,
            text=True,
            timeout=timeout,
        )


def _env() -> dict[str, str]:
    """The README's environment: the venv first on PATH and as the ament/CMake underlay;
    the loopback DDS variables (conftest) are inherited; no user colcon defaults."""
    env = dict(os.environ)
    for var in ("PYTHONPATH", "COLCON_PREFIX_PATH", "COLCON_DEFAULTS_FILE"):
        env.pop(var, None)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["VIRTUAL_ENV"] = str(VENV)
    env["AMENT_PREFIX_PATH"] = str(VENV)
    env["CMAKE_PREFIX_PATH"] = str(VENV)
    return env


def _copy_repository(dest: Path) -> None:
    for name in COPIED:
        shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__"))


def _robot_vision_msgs(dest: Path) -> None:
    (dest / "msg").mkdir(parents=True)
    (dest / "package.xml").write_text(ROBOT_VISION_MSGS_XML)
    (dest / "CMakeLists.txt").write_text(ROBOT_VISION_MSGS_CMAKE)
    (dest / "msg" / "WorkspaceMarker.msg").write_text("string robot\n")


@pytest.fixture(scope="module")
def workspace(rclpy_ready: None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Workspace]:
    if not COLCON.exists():
        pytest.skip("colcon is not installed (pip install -e '.[colcon]'; make setup does)")
    root = tmp_path_factory.mktemp("colcon") / "ws"
    _copy_repository(root / "src" / "vlaskills")
    _robot_vision_msgs(root / "src" / "robot_msgs" / "vision_msgs")
    env = _env()
    env["COLCON_HOME"] = str(root.parent / "colcon_home")
    listed = subprocess.run(
        [str(COLCON), "list"], cwd=root, env=env, capture_output=True, text=True, timeout=120
    )
    assert listed.returncode == 0, listed.stderr
    command = [
        str(COLCON),
        "build",
        "--event-handlers",
        "console_cohesion+",
        "desktop_notification-",
        "--cmake-args",
        f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python'}",
        "-DBUILD_TESTING=OFF",
        "-DCMAKE_DISABLE_FIND_PACKAGE_tf2_msgs=ON",
    ]
    start = time.monotonic()
    built = subprocess.run(
        command, cwd=root, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT
    )
    build_s = time.monotonic() - start
    assert built.returncode == 0, f"colcon build failed:\n{built.stdout[-6000:]}\n{built.stderr}"
    ws = Workspace(root, build_s, listed.stdout, {})
    (root / "probe.py").write_text(PROBE)
    probe = ws.sourced(f"{VENV / 'bin' / 'python'} {root / 'probe.py'}")
    assert probe.returncode == 0, probe.stderr
    yield Workspace(root, build_s, listed.stdout, json.loads(probe.stdout.strip().splitlines()[-1]))
    shutil.rmtree(root.parent, ignore_errors=True)


def _under(path: str, prefix: Path) -> bool:
    return Path(path).resolve().is_relative_to(prefix.resolve())


def test_colcon_sees_each_package_once(workspace: Workspace) -> None:
    """The bundled copies carry COLCON_IGNORE: beside the robot's vision_msgs there is no
    second package of that name (colcon refuses duplicates)."""
    rows = sorted(tuple(line.split("\t")[:2]) for line in workspace.packages.splitlines())
    assert rows == [
        ("vision_msgs", "src/robot_msgs/vision_msgs"),
        ("vlaskills", "src/vlaskills/packaging/ros/vlaskills"),
        ("vlaskills_interfaces", "src/vlaskills/interfaces/vlaskills_interfaces"),
    ]


def test_interfaces_import_from_the_install_space(workspace: Workspace) -> None:
    probe = workspace.probe
    assert _under(
        probe["files"]["vlaskills_interfaces"], workspace.install / "vlaskills_interfaces"
    )
    assert _under(probe["prefix"]["vlaskills_interfaces"], workspace.install)
    # serialised and back through the type support this build compiled
    assert probe["goal"] == ["the red mug", "wrist", 2.5]


def test_node_entry_point_and_cli_run_from_the_install(workspace: Workspace) -> None:
    node = workspace.install / "vlaskills" / "lib" / "vlaskills" / "vlaskills_node"
    assert node.is_file() and os.access(node, os.X_OK)
    ran = workspace.sourced(f"{node} --help")
    assert ran.returncode == 0, ran.stderr
    assert "usage:" in ran.stdout and "vlaskills_node" in ran.stdout
    cli = workspace.sourced("command -v vlaskills && vlaskills --help")
    assert cli.returncode == 0, cli.stderr
    assert cli.stdout.splitlines()[0] == str(workspace.install / "vlaskills" / "bin" / "vlaskills")
    assert "ros" in cli.stdout
    # the package is the installed copy, not the venv's editable one
    assert _under(workspace.probe["files"]["vlaskills"], workspace.install / "vlaskills" / "lib")


def test_config_is_installed_and_is_the_default(workspace: Workspace) -> None:
    share = Path(workspace.probe["share"])
    assert share == workspace.install / "vlaskills" / "share" / "vlaskills"
    expected = [p.relative_to(ROOT / "config") for p in (ROOT / "config").rglob("*") if p.is_file()]
    assert {Path("default.yaml"), Path("fastdds_localhost.xml")} <= set(expected)
    assert any(p.parts[0] == "trees" for p in expected)
    for rel in expected:
        installed = share / "config" / rel
        assert installed.read_bytes() == (ROOT / "config" / rel).read_bytes(), rel
    assert Path(workspace.probe["default_config"]) == share / "config" / "default.yaml"
    # the launch example and its parameters, where `ros2 launch vlaskills ...` looks
    for name in ("vlaskills.launch.py", "vlaskills_params.yaml"):
        installed = share / "launch" / name
        assert installed.read_bytes() == (ROOT / "examples" / "launch" / name).read_bytes()


def test_the_workspace_vision_msgs_is_used_not_the_bundled(workspace: Workspace) -> None:
    probe = workspace.probe
    robot = workspace.install / "vision_msgs"
    assert _under(probe["files"]["vision_msgs"], robot)
    assert probe["prefix"]["vision_msgs"] == str(robot)
    assert probe["marker"] == "r1"  # the robot's own message
    assert f"vision_msgs provided by {robot}" in workspace.log("vlaskills")
    prefix = workspace.install / "vlaskills"
    assert not (prefix / "share" / "vision_msgs").exists()
    assert not list(prefix.glob("lib/python3*/site-packages/vision_msgs"))
    assert not list(prefix.glob("lib/libvision_msgs*"))


def test_a_missing_tf2_msgs_is_built_from_the_bundled_copy(workspace: Workspace) -> None:
    probe = workspace.probe
    prefix = workspace.install / "vlaskills"
    assert "no tf2_msgs found; building the bundled interfaces/tf2_msgs" in workspace.log(
        "vlaskills"
    )
    assert _under(probe["files"]["tf2_msgs"], prefix)
    assert probe["prefix"]["tf2_msgs"] == str(prefix)
    assert probe["tf"] == ["camera_optical", 0.25]


def test_the_bundled_copy_goes_once_another_is_found(workspace: Workspace) -> None:
    """Last in the module: it rebuilds vlaskills. From a shell that sourced the workspace
    (install/vlaskills, holding the bundled tf2_msgs, is then first on CMAKE_PREFIX_PATH),
    with tf2_msgs no longer made missing: the venv's is found, the bundled copy removed."""
    rebuilt = workspace.sourced(
        f"{COLCON} build --packages-select vlaskills --event-handlers desktop_notification- "
        "--cmake-args -DCMAKE_DISABLE_FIND_PACKAGE_tf2_msgs=OFF",
        timeout=BUILD_TIMEOUT,
        cwd=workspace.root,
    )
    assert rebuilt.returncode == 0, rebuilt.stdout[-4000:] + rebuilt.stderr
    log = workspace.log("vlaskills")
    assert f"tf2_msgs provided by {VENV / 'share' / 'tf2_msgs'}" in log
    assert "the bundled tf2_msgs of an earlier build is removed" in log
    prefix = workspace.install / "vlaskills"
    left = [
        p
        for p in prefix.rglob("*tf2_msgs*")
        if not p.is_relative_to(prefix / "share" / "vlaskills" / "interfaces")
    ]
    assert left == []
    found = workspace.sourced(
        f"{VENV / 'bin' / 'python'} -c 'import tf2_msgs; print(tf2_msgs.__file__)'"
    )
    assert found.returncode == 0, found.stderr
    assert _under(found.stdout.strip(), VENV)
