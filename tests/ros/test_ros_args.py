"""Standard ``--ros-args`` on ``vlaskills ros``: namespace, node name, remaps, -p, a params
file, the log level; the node's inputs and outputs on the ROS graph, as ``ros2 node info``
reads them; malformed ROS arguments as usage errors.

One real node for the module, started as a robot's launch file would start it::

    vlaskills ros --localhost --ros-args -r __ns:=/robot1
        -r /camera/color/image_raw:=/head/rgb (+ depth, CameraInfo)
        -p target_query:=motorcycle --params-file P --log-level debug

fed by this process with the real Middlebury RGB-D frame on /head/* only (header frame
``head_optical_frame``, so what the node publishes can only come from those topics).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from typing import Any

import pytest

from tests.ros.rosutil import ROOT, Proc, wait_until
from vlaskills.ros.rosargs import python_log_level, split_ros_args

NS, NAME = "/robot1", "vlaskills_node"
HEAD = {  # the node's default input topic -> where this robot's camera publishes
    "/camera/color/image_raw": "/head/rgb",
    "/camera/aligned_depth_to_color/image_raw": "/head/depth",
    "/camera/color/camera_info": "/head/camera_info",
}
HEAD_FRAME = "head_optical_frame"
OUTPUTS = {
    "/robot1/vision/detections": "vision_msgs/msg/Detection2DArray",
    "/robot1/vision/object_pose": "geometry_msgs/msg/PoseStamped",
    "/robot1/vision/markers": "visualization_msgs/msg/MarkerArray",
    "/robot1/vision/debug_image": "sensor_msgs/msg/Image",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",  # the aggregator's, absolute
}
PARAMS_FILE = """\
/**:
  ros__parameters:
    detection.score_threshold: 0.15  # the default detector is weak on this frame
    continuous.max_rate: 5.0
"""


# --- pure Python: splitting the command line ---------------------------------------------
@pytest.mark.parametrize(
    ("argv", "own", "ros"),
    [
        (["--localhost"], ["--localhost"], []),
        (
            ["--localhost", "--ros-args", "-r", "__ns:=/r", "-p", "a:=1"],
            ["--localhost"],
            ["--ros-args", "-r", "__ns:=/r", "-p", "a:=1"],
        ),
        (  # `--` ends the ROS section; what follows is the command's again
            ["--ros-args", "--log-level", "debug", "--", "--json", "-p", "x:=2"],
            ["--json", "-p", "x:=2"],
            ["--ros-args", "--log-level", "debug"],
        ),
        (
            ["-p", "a:=1", "--ros-args", "-r", "x:=y", "--", "-v", "--ros-args", "-p", "b:=2"],
            ["-p", "a:=1", "-v"],
            ["--ros-args", "-r", "x:=y", "--ros-args", "-p", "b:=2"],
        ),
    ],
)
def test_split_ros_args(argv, own, ros):
    assert split_ros_args(argv) == (own, ros)


@pytest.mark.parametrize(
    ("ros", "level"),
    [
        ([], None),
        (["--ros-args", "--log-level", "debug"], 10),
        (["--ros-args", "--log-level", "WARN"], 30),
        (["--ros-args", "--log-level", "rcl:=debug"], None),  # one logger: not ours
    ],
)
def test_python_log_level_follows_a_global_ros_log_level(ros, level):
    assert python_log_level(ros) == level


# --- malformed ROS arguments: a usage error, no traceback --------------------------------
@pytest.mark.parametrize(
    ("ros", "says"),
    [
        (["-r", "bad"], "Couldn't parse remap rule: '-r bad'"),
        (["-r", "__ns:=robot1"], "Couldn't parse remap rule: '-r __ns:=robot1'"),  # relative
        (["--log-level", "loud"], "Couldn't parse log level"),
        (["--no-such-flag"], "unknown ROS argument(s) --no-such-flag"),
    ],
)
def test_a_malformed_ros_argument_is_a_usage_error(rclpy_ready, ros, says):
    command = [sys.executable, "-m", "vlaskills", "ros", "--localhost", "--json"]
    done = subprocess.run(
        [*command, "--ros-args", *ros], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2, done.stderr[-2000:]
    envelope = json.loads(done.stdout)
    assert envelope["ok"] is False and envelope["skill"] == "ros"
    assert envelope["failure"]["code"] == "INVALID_INPUT"
    assert says in envelope["failure"]["message"]
    assert envelope["failure"]["hints"][0]["args"] == {"argument": "--ros-args"}
    assert "Traceback" not in done.stderr


def test_ros_args_belong_to_the_ros_command_only():
    from vlaskills.cli import main

    assert main(["plugins", "--ros-args", "-r", "a:=b"]) == 2


# --- a real node under a namespace, with remapped inputs ---------------------------------
@pytest.fixture(scope="module")
def head_camera(ros_client: Any) -> Iterator[Any]:
    """The Middlebury RGB-D frame on /head/rgb, /head/depth and /head/camera_info at 5 Hz."""
    from sensor_msgs.msg import Image

    from vlaskills.ros.sample_camera import SampleCamera
    from vlaskills.samples import sample_frame

    camera = SampleCamera(ros_client.node, sample_frame()[0], prefix="/head")
    camera.color_pub = ros_client.publisher(Image, "/head/rgb", 5)
    camera.depth_pub = ros_client.publisher(Image, "/head/depth", 5)
    camera.info_pub = ros_client.publisher(type(camera.info), "/head/camera_info", 5)
    for msg in (camera.color, camera.depth, camera.info):
        msg.header.frame_id = HEAD_FRAME
    stop = threading.Event()

    def run() -> None:
        while not stop.wait(0.2):
            camera.publish()

    thread = threading.Thread(target=run, name="head-camera", daemon=True)
    thread.start()
    yield camera
    stop.set()
    thread.join(5)


@pytest.fixture(scope="module")
def robot1_node(head_camera: Any, ros_client: Any, tmp_path_factory: Any) -> Iterator[Proc]:
    from vision_msgs.msg import Detection2DArray

    params = tmp_path_factory.mktemp("ros_args") / "params.yaml"
    params.write_text(PARAMS_FILE)
    remaps = [arg for pair in HEAD.items() for arg in ("-r", ":=".join(pair))]
    proc = Proc(
        [
            sys.executable,
            "-m",
            "vlaskills",
            "ros",
            "--localhost",
            "--ros-args",
            "-r",
            f"__ns:={NS}",
            *remaps,
            "-p",
            "target_query:=motorcycle",
            "--params-file",
            str(params),
            "--log-level",
            "debug",
        ],
        "robot1",
    )
    detections = ros_client.subscribe(Detection2DArray, f"{NS}/vision/detections")
    try:
        ros_client.wait_for_node_ready(f"{NS.strip('/')}/{NAME}", timeout=180)
        wait_until(lambda: len(detections), 60, "detections on /robot1/vision/detections")
    except AssertionError as exc:
        raise AssertionError(f"{exc}; the node's log:\n{proc.log()[-4000:]}") from None
    proc.detections = detections  # type: ignore[attr-defined]
    yield proc
    assert proc.alive(), f"the node died:\n{proc.log()[-3000:]}"
    assert proc.stop() == 0, proc.log()[-3000:]


def test_the_node_reads_the_remapped_topics_and_publishes_under_its_namespace(robot1_node):
    latest = wait_until(
        lambda: [m for m in robot1_node.detections.snapshot() if m.detections],
        30,
        "a detection of the target",
    )[-1]
    assert latest.header.frame_id == HEAD_FRAME  # the frame came from /head/*
    labels = [d.results[0].hypothesis.class_id for d in latest.detections]
    assert labels[0] == "motorcycle", labels  # target_query from -p: the target first


def test_ros_node_info_lists_the_inputs_and_outputs(robot1_node, ros_client):
    """What ``ros2 node info /robot1/vlaskills_node`` shows, through the same graph API."""
    node = ros_client.node

    def graph() -> tuple[dict[str, list[str]], dict[str, list[str]]] | None:
        subs = dict(node.get_subscriber_names_and_types_by_node(NAME, NS))
        pubs = dict(node.get_publisher_names_and_types_by_node(NAME, NS))
        ready = set(HEAD.values()) <= set(subs) and set(OUTPUTS) <= set(pubs)
        return (subs, pubs) if ready else None

    subs, pubs = wait_until(graph, 30, "the node's topics on the graph", poll=0.5)
    assert subs["/head/rgb"] == ["sensor_msgs/msg/Image"]
    assert subs["/head/depth"] == ["sensor_msgs/msg/Image"]
    assert subs["/head/camera_info"] == ["sensor_msgs/msg/CameraInfo"]
    assert not set(HEAD) & set(subs), "a default input topic was not remapped"
    for topic, type_name in OUTPUTS.items():
        assert pubs[topic] == [type_name], topic
    # one node: no hidden helper node holds the camera subscriptions
    nodes = node.get_node_names_and_namespaces()
    assert (NAME, NS) in nodes
    assert not [n for n, ns in nodes if n.startswith(f"{NAME}_")], nodes


def test_parameters_from_the_ros_args_and_the_params_file(robot1_node, ros_client):
    from rcl_interfaces.srv import GetParameters

    request = GetParameters.Request(names=["target_query", "detection.score_threshold"])
    values = ros_client.call(GetParameters, f"{NS}/{NAME}/get_parameters", request).values
    assert values[0].string_value == "motorcycle"  # -p
    assert values[1].double_value == pytest.approx(0.15)  # --params-file, /** matches


def test_actions_are_under_the_namespace(robot1_node, ros_client):
    goal = ros_client.goal("find_object", query="the motorcycle")
    status, result, _ = ros_client.run_goal(
        "find_object", goal, namespace=f"{NS}/vlaskills", timeout=120
    )
    assert status == 4, (result.failure.code, result.failure.message)  # SUCCEEDED
    assert result.target.label == "motorcycle"


def test_the_log_shows_debug_level(robot1_node):
    log = robot1_node.log()
    logger = re.escape(f"{NS.strip('/')}.{NAME}")  # rcl's logger of /robot1/vlaskills_node
    ours = re.search(rf"\[DEBUG\] \[[0-9.]+\] \[{logger}\]: (.*)", log)
    assert ours, log[-3000:]
    assert ours.group(1).startswith(f"{NS}/{NAME}: ROS arguments --ros-args -r __ns:={NS}")


def test_python_m_vlaskills_ros_takes_a_node_name_and_namespace(rclpy_ready, ros_client):
    """``python -m vlaskills.ros`` reads the same ROS arguments (unconfigured: no models)."""
    proc = Proc(
        [
            sys.executable,
            "-m",
            "vlaskills.ros",
            "--no-autostart",
            "--ros-args",
            "-r",
            "__node:=renamed",
            "-r",
            "__ns:=/robot2",
        ],
        "robot2",
    )
    try:
        wait_until(
            lambda: ("renamed", "/robot2") in ros_client.node.get_node_names_and_namespaces(),
            60,
            "/robot2/renamed on the graph",
            poll=0.5,
        )
        assert ros_client.lifecycle_state("robot2/renamed") == "unconfigured"
    finally:
        assert proc.stop() == 0, proc.log()[-3000:]


# --- the launch example (launch_ros is not on PyPI: it is never run here) ----------------
LAUNCH = ROOT / "examples" / "launch"
PROVEN_NODE_ARGUMENTS = {  # what the tests above prove, in launch_ros's words
    "package",
    "executable",
    "name",  # -r __node:=
    "namespace",  # -r __ns:=
    "remappings",  # -r FROM:=TO
    "parameters",  # --params-file (a /** key), as launch_ros writes dicts too
    "ros_arguments",  # --log-level
    "output",  # launch's own: where the node's output goes
}


def test_the_launch_example_uses_only_proven_arguments():
    import ast

    import yaml

    from vlaskills.config import Config
    from vlaskills.ros.params import NODE_PARAMS, config_param_specs

    tree = ast.parse((LAUNCH / "vlaskills.launch.py").read_text())
    nodes = [
        call
        for call in ast.walk(tree)
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "Node"
    ]
    assert len(nodes) == 1
    used = {keyword.arg for keyword in nodes[0].keywords}
    assert used <= PROVEN_NODE_ARGUMENTS, used - PROVEN_NODE_ARGUMENTS
    assert {"namespace", "remappings", "parameters", "ros_arguments"} <= used
    remapped = ast.literal_eval(
        next(
            n.value
            for n in ast.walk(tree)
            if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "INPUTS"
        )
    )
    assert set(remapped) == set(HEAD)  # the node's default inputs, as this module remaps

    data = yaml.safe_load((LAUNCH / "vlaskills_params.yaml").read_text())
    assert list(data) == ["/**"]  # matches the node under any namespace
    known = {s.name for s in (*NODE_PARAMS, *config_param_specs(Config()))}
    assert set(data["/**"]["ros__parameters"]) <= known
