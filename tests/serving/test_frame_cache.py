"""Per-frame results shared between skills: the detector runs once per frame and config.

Real models; forward passes are counted by the detector's own ``model.<member>`` stages
in each run's timings (a stage is recorded only when the network runs)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vlaskills.config import override_config
from vlaskills.perception.frame_cache import FrameCache, frame_key
from vlaskills.runtime import Perception
from vlaskills.serving import SkillServer
from vlaskills.types import Frame

CHAIN = (
    ("find_object", {"query": "motorcycle"}),
    ("verify_object", {"description": "the red motorcycle"}),
    ("localize_pose", {"query": "motorcycle"}),
    ("propose_grasp", {"query": "motorcycle"}),
)
CHAIN_SKILLS = ("find_object", "localize_pose", "propose_grasp")
STAMPED = {"source": "camera:7 (test)", "stamp_ns": 1_700_000_000_123_456_789}


def _fresh(perception: Perception, size: int = 8) -> Perception:
    """The session's loaded backends with an empty cache of its own."""
    runtime = perception.derive(override_config(perception.config, [f"frame_cache.size={size}"]))
    runtime.frame_cache = FrameCache(size)  # runtimes derived from it (overrides) share it
    return runtime


def _detector_passes(server: SkillServer, frame: Frame, skill: str, args: dict, overrides=()):
    context = server.context()
    server.run(skill, frame, args, overrides, context)
    return sum(1 for stage in context.timings.ms if stage == "model.nanodet")


@pytest.mark.model
@pytest.mark.parametrize("stamped", [True, False], ids=["source+stamp", "pixels"])
def test_find_verify_localize_grasp_on_one_frame_run_the_detector_once(
    perception: Perception, motorcycle: Frame, stamped: bool
):
    frame = replace(motorcycle, **STAMPED) if stamped else motorcycle
    runtime = _fresh(perception)
    server = SkillServer(runtime)
    passes = [_detector_passes(server, frame, skill, args) for skill, args in CHAIN]
    assert passes == [1, 0, 0, 0]
    assert runtime.frame_cache.misses["detections"] == 1
    assert runtime.frame_cache.hits["detections"] == 3
    # the target's mask is made once too (find, localize and grasp segment it)
    assert runtime.frame_cache.misses["masks"] >= 1 and runtime.frame_cache.hits["masks"] >= 2


@pytest.mark.model
def test_the_second_look_and_the_shape_fit_are_made_once_per_frame(
    perception: Perception, middlebury: Frame
):
    # the small yellow bottle needs the tiled second look (zoom) and is posed at its
    # cylinder's axis: localize and grasp after the find reuse both
    frame = replace(middlebury, **STAMPED)
    runtime = _fresh(perception)
    server = SkillServer(runtime)
    steps = [(s, {"query": "the yellow bottle"}) for s in CHAIN_SKILLS]
    passes = [_detector_passes(server, frame, skill, args) for skill, args in steps]
    assert runtime.frame_cache.misses["zoom"] == 1, passes
    assert runtime.frame_cache.hits["zoom"] == 2
    assert passes[1:] == [0, 0]  # no forward pass of the detector, tiles included
    assert runtime.frame_cache.misses["centre"] == 1 and runtime.frame_cache.hits["centre"] == 1


@pytest.mark.model
def test_another_frame_or_another_detector_config_misses(perception: Perception, motorcycle: Frame):
    frame = replace(motorcycle, **STAMPED)
    server = SkillServer(_fresh(perception, size=32))  # room for every frame below
    find = CHAIN[0]
    assert _detector_passes(server, frame, *find) == 1
    assert _detector_passes(server, frame, *find) == 0
    later = replace(frame, stamp_ns=frame.stamp_ns + 33_000_000)  # the next capture
    assert _detector_passes(server, later, *find) == 1
    other_camera = replace(frame, source="camera:8 (test)")
    assert _detector_passes(server, other_camera, *find) == 1
    # no source and stamp: the pixels decide; one changed pixel is another image
    unstamped = replace(frame, source="", stamp_ns=0)
    assert _detector_passes(server, unstamped, *find) == 1
    assert _detector_passes(server, replace(unstamped, frame_id="other_tf_frame"), *find) == 0
    edited = unstamped.rgb.copy()
    edited[0, 0] ^= 1
    assert _detector_passes(server, replace(unstamped, rgb=edited), *find) == 1
    # another detector (a per-call backend switch): its own pass, not the fusion's result
    context = server.context()
    server.run(find[0], frame, find[1], ["detector.backend=mobilenet_ssd"], context)
    assert "model" in context.timings.ms and "model.nanodet" not in context.timings.ms
    # another candidate threshold of a member (the config that made the candidates)
    changed = override_config(server.config, ["detector.nanodet.candidate_threshold=0.25"])
    other = SkillServer(server.perception.derive(changed))  # the same cache, shared
    assert other.perception.frame_cache is server.perception.frame_cache
    assert _detector_passes(other, frame, *find) == 1
    # a core threshold is applied after the detector: the same candidates, re-selected
    relaxed = ["detection.score_threshold=0.2"]
    context = server.context()
    server.run(find[0], frame, find[1], relaxed, context)
    assert "model.nanodet" not in context.timings.ms


def test_the_key_is_source_and_stamp_else_the_pixels_never_the_frame_id():
    rgb = np.zeros((4, 6, 3), dtype=np.uint8)
    a = Frame(rgb, source="ros:1 (/image)", stamp_ns=5)
    assert frame_key(a) == ("stamp", "ros:1 (/image)", 5)
    assert frame_key(replace(a, frame_id="base_link")) == frame_key(a)
    plain = Frame(rgb)
    assert frame_key(plain) == frame_key(Frame(rgb.copy(), frame_id="x"))
    brighter = rgb.copy()
    brighter[1, 2, 0] = 1
    assert frame_key(Frame(brighter)) != frame_key(plain)
    with_depth = Frame(rgb, depth=np.ones((4, 6), dtype=np.float32))
    assert frame_key(with_depth) != frame_key(plain)
    assert frame_key(Frame(rgb, source="file:a.png")) == frame_key(plain)  # stamp unknown


def test_the_pixels_are_hashed_once_per_frame_object():
    rgb = np.zeros((8, 8, 3), np.uint8)
    frame = Frame(rgb, np.ones((8, 8), np.float32))
    key = frame_key(frame)
    rgb[0, 0, 0] = 1  # edited in place: the same capture to the cache (documented)
    assert frame_key(frame) == key
    assert frame_key(Frame(rgb, frame.depth)) != key  # a new Frame is hashed anew
    assert frame_key(replace(frame, frame_id="other")) != key  # replace() hashes anew too


def test_the_cache_is_bounded_least_recently_used_and_can_be_off():
    frames = [Frame(np.full((2, 2, 3), i, dtype=np.uint8)) for i in range(3)]
    calls: list[int] = []

    def compute(i: int):
        return lambda: calls.append(i) or i

    cache = FrameCache(2)
    for i in (0, 1, 0, 2, 0, 1):  # 1 is dropped when 2 comes (0 was used last)
        assert cache.get_or_compute(frames[i], "detections", "cfg", compute(i)) == i
    assert calls == [0, 1, 2, 1] and len(cache) == 2
    assert cache.get_or_compute(frames[0], "detections", "other cfg", compute(0)) == 0
    assert calls == [0, 1, 2, 1, 0]
    off = FrameCache(0)
    for _ in range(2):
        off.get_or_compute(frames[0], "detections", "cfg", compute(9))
    assert calls[-2:] == [9, 9] and len(off) == 0
    with pytest.raises(ValueError, match="expected >= 0"):
        FrameCache(-1)


def test_the_cache_size_is_a_ranged_config_field():
    from vlaskills.config import load_config
    from vlaskills.failures import ConfigError

    assert load_config().frame_cache.size == Perception().frame_cache.size > 0
    assert load_config(overrides=["frame_cache.size=0"]).frame_cache.size == 0
    with pytest.raises(ConfigError, match=r"frame_cache\.size"):
        load_config(overrides=["frame_cache.size=-1"])


def test_an_uncached_runtime_stays_uncached_when_derived():
    """The bench times one frame again and again on runtimes it derives (box masks, no
    zoom): each must compute, never answer from a cache the derivation brought back."""
    uncached = Perception().uncached()
    derived = uncached.derive(override_config(uncached.config, ["segmenter.backend=box"]))
    assert uncached.frame_cache.size == derived.frame_cache.size == 0
    assert Perception().frame_cache.size > 0  # the default keeps a cache
