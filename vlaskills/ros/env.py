"""Keeping DDS on the loopback: the environment tests, benchmarks and demos run ROS 2 in.

By default Fast DDS announces itself by multicast on every network interface.
On a shared machine (CI, a developer box) every process that starts rclpy
should run with:

- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` — discovery stays on this host;
- a ``ROS_DOMAIN_ID`` of its own (1..100) — parallel runs do not see each other;
- ``FASTRTPS_DEFAULT_PROFILES_FILE=config/fastdds_localhost.xml`` — shared memory
  with a segment large enough for images, UDP on 127.0.0.1 only.

The node never sets these itself (a robot's deployment decides); ``vlaskills ros
--localhost``, the benchmark and the test harness do. They must be in the
environment before rclpy initialises (set them in ``os.environ`` or pass the
returned mapping to a child process).
"""

from __future__ import annotations

import fcntl
import os
import random
import re
from collections.abc import Iterable, MutableMapping
from pathlib import Path

from ..resources import data_dir

__all__ = ["FASTDDS_PROFILE", "SHM_DIR", "localhost_env", "remove_shm_zombies", "shm_files"]

SHM_DIR = Path("/dev/shm")
_SEGMENT = re.compile(r"^(fastrtps|fastdds)_[0-9a-z]{16}$")
_PORT = re.compile(r"^(fastrtps|fastdds)_port\d+$")
_MUTEX = re.compile(r"^sem\.((fastrtps|fastdds)_port\d+)_mutex$")

FASTDDS_PROFILE = data_dir("config") / "fastdds_localhost.xml"


def localhost_env(
    env: MutableMapping[str, str] | None = None, domain_id: int | None = None
) -> MutableMapping[str, str]:
    """Set the loopback-only variables in ``env`` (default: ``os.environ``); returns it.

    Discovery range and profile are forced; the domain is ``domain_id``, else the one
    already set, else a random one in 1..100.
    """
    env = os.environ if env is None else env
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated; warns, and conflicts with the range
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    elif not env.get("ROS_DOMAIN_ID"):
        env["ROS_DOMAIN_ID"] = str(random.randint(1, 100))
    if FASTDDS_PROFILE.exists():
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)
    return env


def shm_files(shm_dir: Path = SHM_DIR) -> set[str]:
    """Names of Fast DDS shared-memory files (segments, ports, their locks and mutexes)."""
    try:
        names = os.listdir(shm_dir)
    except FileNotFoundError:
        return set()
    return {
        n for n in names if n.startswith(("fastrtps_", "fastdds_", "sem.fastrtps_", "sem.fastdds_"))
    }


def _locked(path: Path) -> bool:
    """Whether a live process holds ``path`` (Fast DDS flocks its _el/_sl files)."""
    try:
        with open(path, "ab") as fd:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except FileNotFoundError:
        return False
    except OSError:
        return True
    return False


def remove_shm_zombies(
    candidates: Iterable[str] | None = None, shm_dir: Path = SHM_DIR
) -> list[str]:
    """Remove Fast DDS shared-memory files that no live process holds; returns their names.

    A segment or port is in use while its ``_el``/``_sl`` lock file is locked (as
    ``fastdds shm clean`` decides); this also removes a port left without any lock
    file and its ``sem.*_mutex``, which that tool misses. Only ``candidates`` are
    considered when given (e.g. the files that appeared during a test run), so files
    of other, live runs on the machine are never touched.
    """
    names = shm_files(shm_dir)
    allowed = names if candidates is None else names & set(candidates)
    zombies: set[str] = set()
    for name in names:
        if not (_SEGMENT.match(name) or _PORT.match(name)):
            continue
        locks = [shm_dir / f"{name}{suffix}" for suffix in ("_el", "_sl")]
        if any(_locked(lock) for lock in locks if lock.exists()):
            continue
        zombies.update({name, f"{name}_el", f"{name}_sl", f"sem.{name}_mutex"})
    for name in names:  # locks and mutexes whose segment or port is gone
        base = name.removesuffix("_el").removesuffix("_sl")
        mutex = _MUTEX.match(name)
        owner = mutex.group(1) if mutex else base
        if owner != name and owner not in names and not _locked(shm_dir / name):
            zombies.add(name)
    removed = []
    for name in sorted(zombies & allowed):
        try:
            (shm_dir / name).unlink()
            removed.append(name)
        except FileNotFoundError:
            continue
    return removed
