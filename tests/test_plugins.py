"""The plugin system: built-ins, third-party entry points, broken plugins, the author docs."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from vlaskills import hookimpl, hookspecs
from vlaskills.backends import Role
from vlaskills.config import RoleConfig
from vlaskills.failures import BackendError
from vlaskills.models import ModelStore
from vlaskills.plugins import DEFAULT_PLUGINS, Registry, model_catalogue
from vlaskills.runtime import Perception

ROOT = Path(__file__).resolve().parent.parent
PLUGINS = Path(__file__).parent / "assets" / "plugins"


@pytest.fixture
def site(tmp_path: Path) -> Path:
    """A site dir with two 'installed' distributions declaring vlaskills entry points."""
    for dist, version, entry in (
        ("acme_vision", "1.2.3", "acme = acme_vision"),
        ("acme_broken", "0.1.0", "acme_broken = broken_plugin"),
    ):
        info = tmp_path / f"{dist}-{version}.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
        (info / "entry_points.txt").write_text(f"[vlaskills]\n{entry}\n")
    for module in ("acme_vision.py", "broken_plugin.py"):
        (tmp_path / module).write_text((PLUGINS / module).read_text())
    return tmp_path


def vlaskills(*args: str, pythonpath: Path | None = None, **env: str):
    environ = {**os.environ, **env}
    if pythonpath:
        environ["PYTHONPATH"] = f"{pythonpath}{os.pathsep}{environ.get('PYTHONPATH', '')}"
    proc = subprocess.run(
        [sys.executable, "-m", "vlaskills", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=environ,
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def test_builtins_are_registered_as_plugins_with_their_provider():
    registry = Registry.discover(entry_points=False)
    names = {(info.role, info.name) for info in registry.backends.values()}
    assert {
        (Role.DETECTOR, "mobilenet_ssd"),
        (Role.SEGMENTER, "u2netp"),
        (Role.SEGMENTER, "grabcut"),
        (Role.SEGMENTER, "depth"),
        (Role.SEGMENTER, "box"),
        (Role.TEXT_MATCHER, "minilm"),
        (Role.VERIFIER, "color"),
    } <= names
    assert all(i.package == "vlaskills" for i in registry.backends.values())
    assert not registry.problems


@pytest.mark.model
def test_plugins_json_lists_every_backend_with_model_status():
    proc = vlaskills("plugins", "--json")
    assert proc.returncode == 0
    payload = json.loads(proc.stdout)
    assert payload["ok"] is True and payload["skill"] == "plugins"  # the DESIGN.md envelope
    rows = {(r["role"], r["name"]): r for r in payload["result"]["backends"]}
    ssd = rows[("detector", "mobilenet_ssd")]
    assert ssd["models"] == {"ssd_mobilenetv2_oidv4": "ready"} and not ssd["selected"]
    assert ssd["package"] == "vlaskills" and ssd["version"]
    nanodet = rows[("detector", "nanodet")]
    assert nanodet["models"] == {"nanodet_coco": "ready"} and not nanodet["selected"]
    # the default is the fusion of those two; it is the one selected detector
    assert rows[("detector", "fusion")]["selected"]
    assert [r["name"] for r in rows.values() if r["role"] == "detector" and r["selected"]] == [
        "fusion"
    ]
    assert rows[("segmenter", "box")]["models"] == {}


@pytest.mark.model
def test_third_party_entry_point_plugin_is_listed_and_runs(site: Path, samples: Path):
    proc = vlaskills("plugins", "--json", pythonpath=site)
    listing = json.loads(proc.stdout)["result"]
    red = next(r for r in listing["backends"] if r["name"] == "red_blob")
    assert (red["role"], red["package"], red["version"]) == ("detector", "acme_vision", "1.2.3")
    # the broken one is reported, and did not take the tool down
    assert [p["plugin"] for p in listing["problems"]] == ["acme_broken"]
    assert "not installed" in listing["problems"][0]["error"]

    found = vlaskills(
        "find",
        str(samples / "coffee.png"),
        "--query",
        "red blob",
        "--json",
        "--set",
        "detector.backend=red_blob",
        "--set",
        "segmenter.backend=box",
        "--set",
        "detector.red_blob.dominance=30",
        pythonpath=site,
    )
    assert found.returncode == 0, found.stdout
    assert json.loads(found.stdout)["result"]["target"]["label"] == "red blob"


def test_plugins_can_be_blocked_by_name(site: Path):
    proc = vlaskills(
        "plugins", "--json", pythonpath=site, VLASKILLS_DISABLE_PLUGINS="acme,acme_broken"
    )
    listing = json.loads(proc.stdout)["result"]
    assert not any(r["name"] == "red_blob" for r in listing["backends"])
    assert listing["problems"] == []


def test_duplicate_names_are_refused_naming_both_providers():
    class Copycat:
        @hookimpl
        def register_segmenters(self, register):
            register("grabcut", lambda params, models: None)

    registry = Registry.discover(entry_points=False, extra=[Copycat()])
    assert registry.get("segmenter", "grabcut").package == "vlaskills"
    assert "already registered by vlaskills" in registry.problems[0].error


def test_the_builtin_plugins_register_the_model_catalogue():
    registry = Registry.discover(entry_points=False)
    assert {"ssd_mobilenetv2_oidv4", "u2netp", "all_minilm_l6_v2", "wordnet_lexicon"} <= set(
        registry.models
    )
    assert set(registry.model_providers.values()) == {"vlaskills"}
    # every model a built-in backend names is in the catalogue
    named = {m for info in registry.backends.values() for m in info.models}
    assert named <= set(registry.models)
    assert Perception(registry=registry).models.specs == registry.models


def test_an_in_process_plugin_brings_its_model_and_duplicates_are_refused():
    spec = dataclasses.replace(model_catalogue()["u2netp"], name="tiny_u2netp")

    class Bringer:
        @hookimpl
        def register_models(self, register):
            register(spec)

    class Copycat:
        @hookimpl
        def register_models(self, register):
            register(dataclasses.replace(spec, name="u2netp"))

    class Careless:
        @hookimpl
        def register_models(self, register):
            register({"name": "a dict"})

    registry = Registry.discover(entry_points=False, extra=[Bringer(), Copycat(), Careless()])
    assert registry.models["tiny_u2netp"] is spec
    assert registry.model_providers["tiny_u2netp"] == "(in-process)"
    assert registry.model_providers["u2netp"] == "vlaskills"
    errors = [p.error for p in registry.problems]
    assert "register_models: model 'u2netp' is already registered by vlaskills" in errors[0]
    assert "expected a ModelSpec, got {'name': 'a dict'}" in errors[1]


def test_models_list_shows_a_third_party_plugins_model(site: Path):
    proc = vlaskills("models", "list", "--json", pythonpath=site)
    rows = {r["name"]: r for r in json.loads(proc.stdout)["result"]["models"]}
    acme = rows["acme_red_lut"]
    assert (acme["status"], acme["source"]) == ("missing", "pypi:acme-red-lut==1.2.3")
    assert {"ssd_mobilenetv2_oidv4", "u2netp"} <= set(rows)  # beside the built-ins
    text = vlaskills("models", "list", pythonpath=site).stdout
    assert "acme_red_lut" in text and "ACME red-pixel lookup table" in text
    # blocked, the plugin brings no model either
    blocked = vlaskills(
        "models", "list", "--json", pythonpath=site, VLASKILLS_DISABLE_PLUGINS="acme,acme_broken"
    )
    assert "acme_red_lut" not in {r["name"] for r in json.loads(blocked.stdout)["result"]["models"]}


def test_a_backend_that_breaks_its_protocol_is_refused():
    class Hollow:
        @hookimpl
        def register_detectors(self, register):
            register("hollow", lambda params, models: SimpleNamespace(vocabulary=None))

    registry = Registry.discover(entry_points=False, extra=[Hollow()])
    with pytest.raises(BackendError, match="does not implement the Detector protocol"):
        registry.create("detector", RoleConfig("hollow"), ModelStore())


def test_every_hook_is_documented_for_plugin_authors():
    guide = (ROOT / "docs" / "plugins.md").read_text()
    hooks = [name for name in dir(hookspecs) if name.startswith("register_")]
    assert len(hooks) == 5
    for hook in hooks:
        assert re.search(rf"\b{hook}\b", guide), f"{hook} is missing from docs/plugins.md"
    for module in DEFAULT_PLUGINS:
        assert module.rsplit(".", 1)[1] in guide, f"{module} is missing from docs/plugins.md"
