"""Plugin manager and backend registry.

Built-in backends are plugins too (``DEFAULT_PLUGINS``), so first- and
third-party backends travel the same road: each plugin module implements
``register_<role>s(register)`` hooks (see :mod:`vlaskills.hookspecs`), and
``register_models(register)`` for the model files its backends need; the
registry records who provided what. Third-party packages are found through the
``vlaskills`` entry-point group. A plugin that fails to import or register is
reported by ``vlaskills plugins`` and skipped; it never takes the tool down.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import logging
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import partial
from importlib import metadata
from types import ModuleType
from typing import TYPE_CHECKING, Any

import pluggy

from . import hookspecs
from .backends import Detector, Role, Segmenter, TextMatcher, Verifier
from .failures import BackendError, ConfigError
from .hints import Hint
from .model_sources import ModelSpec
from .schema import RoleConfig, build

if TYPE_CHECKING:
    from .models import ModelStore

__all__ = ["DEFAULT_PLUGINS", "ENTRY_POINT_GROUP", "BackendInfo", "Registry", "model_catalogue"]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "vlaskills"
DEFAULT_PLUGINS = (
    "vlaskills.perception_plugins.mobilenet_ssd",
    "vlaskills.perception_plugins.coco_detectors",
    "vlaskills.perception_plugins.fusion",
    "vlaskills.perception_plugins.annotations",
    "vlaskills.perception_plugins.depth_objects",
    "vlaskills.perception_plugins.yolo_onnx",
    "vlaskills.perception_plugins.grounding_dino_onnx",
    "vlaskills.perception_plugins.u2netp",
    "vlaskills.perception_plugins.sam_onnx",
    "vlaskills.perception_plugins.classic_segmenters",
    "vlaskills.perception_plugins.text_matcher",
    "vlaskills.perception_plugins.color",
    "vlaskills.perception_plugins.clip_onnx",
)

_HOOKS = {
    Role.DETECTOR: "register_detectors",
    Role.SEGMENTER: "register_segmenters",
    Role.VERIFIER: "register_verifiers",
    Role.TEXT_MATCHER: "register_text_matchers",
}
_PROTOCOLS: dict[Role, type] = {
    Role.DETECTOR: Detector,
    Role.SEGMENTER: Segmenter,
    Role.VERIFIER: Verifier,
    Role.TEXT_MATCHER: TextMatcher,
}


@dataclass(frozen=True)
class BackendInfo:
    """One registered backend: its role, how to build it, and who provides it."""

    name: str
    role: Role
    factory: Callable[..., Any]
    params: type | None
    models: tuple[str, ...]
    description: str
    package: str
    version: str


@dataclass(frozen=True)
class PluginProblem:
    plugin: str
    error: str


@dataclass
class Registry:
    """Every backend known to this process, keyed by (role, name)."""

    backends: dict[tuple[Role, str], BackendInfo] = field(default_factory=dict)
    problems: list[PluginProblem] = field(default_factory=list)
    models: dict[str, ModelSpec] = field(default_factory=dict)  # the model catalogue
    model_providers: dict[str, str] = field(default_factory=dict)  # model name → package

    @classmethod
    def discover(
        cls, *, entry_points: bool = True, extra: Iterable[ModuleType | object] = ()
    ) -> Registry:
        """Load the built-in plugins, the entry-point plugins and any ``extra`` plugin objects."""
        registry = cls()
        manager = pluggy.PluginManager("vlaskills")
        manager.add_hookspecs(hookspecs)
        blocked = {n for n in os.environ.get("VLASKILLS_DISABLE_PLUGINS", "").split(",") if n}
        for name in blocked:
            manager.set_blocked(name)
        own = ("vlaskills", _own_version())
        for module_name in DEFAULT_PLUGINS:
            registry._add(manager, module_name, partial(importlib.import_module, module_name), own)
        if entry_points:
            for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
                dist = ep.dist
                origin = (dist.name, dist.version) if dist else (ep.value, "")
                registry._add(manager, ep.name, ep.load, origin)
        for plugin in extra:
            name = getattr(plugin, "__name__", type(plugin).__name__)
            registry._add(manager, name, partial(_identity, plugin), ("(in-process)", ""))
        return registry

    def _add(
        self,
        manager: pluggy.PluginManager,
        name: str,
        load: Callable[[], Any],
        origin: tuple[str, str],
    ) -> None:
        if manager.is_blocked(name):
            log.info("plugin %s is blocked by VLASKILLS_DISABLE_PLUGINS", name)
            return
        try:
            plugin = load()
            manager.register(plugin, name=name)
        except Exception as exc:  # a third party's broken plugin must not break the tool
            self.problems.append(PluginProblem(name, f"{type(exc).__name__}: {exc}"))
            log.warning("plugin %s failed to load: %s", name, exc)
            return
        trace = bool(os.environ.get("VLASKILLS_TRACE_PLUGINS"))
        hooks: list[tuple[str, Callable[..., None]]] = [
            ("register_models", self._model_registrar(origin))
        ]
        hooks += [(hook, self._registrar(role, origin)) for role, hook in _HOOKS.items()]
        for hook_name, registrar in hooks:
            for impl in getattr(manager.hook, hook_name).get_hookimpls():
                if impl.plugin is not plugin:
                    continue
                if trace:
                    log.warning("plugin %s: calling %s", name, hook_name)
                try:
                    impl.function(register=registrar)
                except Exception as exc:
                    self.problems.append(PluginProblem(name, f"{hook_name}: {exc}"))
                    log.warning("plugin %s failed in %s: %s", name, hook_name, exc)

    def _model_registrar(self, origin: tuple[str, str]) -> Callable[[ModelSpec], None]:
        def register(spec: ModelSpec) -> None:
            if not isinstance(spec, ModelSpec):
                raise TypeError(f"register_models: expected a ModelSpec, got {spec!r}")
            if spec.name in self.models:
                raise ValueError(
                    f"model '{spec.name}' is already registered by "
                    f"{self.model_providers[spec.name]}; {origin[0]} cannot register it again"
                )
            self.models[spec.name] = spec
            self.model_providers[spec.name] = origin[0]

        return register

    def _registrar(self, role: Role, origin: tuple[str, str]) -> Callable[..., None]:
        def register(
            name: str,
            factory: Callable[..., Any],
            *,
            params: type | None = None,
            models: Iterable[str] = (),
            description: str = "",
        ) -> None:
            if not isinstance(name, str) or not name.isidentifier():
                raise ValueError(f"backend name: expected an identifier, got {name!r}")
            if not callable(factory):
                raise TypeError(f"backend {name}: expected a callable factory, got {factory!r}")
            key = (role, name)
            if key in self.backends:
                taken = self.backends[key]
                raise ValueError(
                    f"{role} backend '{name}' is already registered by {taken.package}; "
                    f"{origin[0]} cannot register it again"
                )
            self.backends[key] = BackendInfo(
                name, role, factory, params, tuple(models), description, origin[0], origin[1]
            )

        return register

    def get(self, role: Role | str, name: str) -> BackendInfo:
        role = Role(role)
        try:
            return self.backends[(role, name)]
        except KeyError:
            available = ", ".join(sorted(n for r, n in self.backends if r is role)) or "none"
            raise ConfigError(
                f"config key '{role}.backend': unknown {role} backend '{name}'; "
                f"available: {available}",
                hints=[Hint.fix_input("pick a backend that `vlaskills plugins` lists", "backend")],
            ) from None

    def by_role(self, role: Role | str) -> list[BackendInfo]:
        role = Role(role)
        return [info for (r, _), info in sorted(self.backends.items()) if r is role]

    def params_for(self, role: Role | str, config: RoleConfig) -> Any:
        """Validate every backend section of ``config``; return the selected backend's params."""
        role = Role(role)
        info = self.get(role, config.backend)
        for name, section in config.params.items():
            if (role, name) not in self.backends:
                known = ", ".join(n for r, n in sorted(self.backends) if r is role)
                raise ConfigError(
                    f"unknown config key '{role}.{name}'; expected 'backend' "
                    f"or a {role} backend name: {known}"
                )
            other = self.backends[(role, name)]
            if other.params is None and section:
                raise ConfigError(
                    f"unknown config key '{role}.{name}.{next(iter(section))}'; "
                    f"backend '{name}' takes no parameters"
                )
            if other.params is not None:
                build(other.params, section, f"{role}.{name}")
        if info.params is None:
            return None
        return build(info.params, config.selected_params, f"{role}.{info.name}")

    def create(self, role: Role | str, config: RoleConfig, models: ModelStore) -> Any:
        """Build (but do not load) the backend that ``config`` selects for ``role``."""
        role = Role(role)
        info = self.get(role, config.backend)
        params = self.params_for(role, config)
        extra: dict[str, Any] = {}
        if "sibling" in inspect.signature(info.factory).parameters:
            # a composite backend (fusion) builds other backends of its role by name,
            # each with its own section of the same config
            def sibling(name: str) -> Any:
                if name == info.name:
                    raise ConfigError(f"{role} backend '{name}' cannot contain itself")
                return self.create(role, RoleConfig(name, config.params), models)

            extra["sibling"] = sibling
        try:
            backend = info.factory(params, models, **extra)
        except ValueError as exc:  # a member that cannot serve (e.g. open vocabulary)
            raise ConfigError(f"config key '{role}.{info.name}': {exc}") from exc
        if not isinstance(backend, _PROTOCOLS[role]):
            raise BackendError(
                f"{role} backend '{info.name}' from {info.package} does not implement the "
                f"{_PROTOCOLS[role].__name__} protocol"
            )
        return backend


@functools.lru_cache(maxsize=4)
def _catalogue(blocked: str) -> dict[str, ModelSpec]:
    return Registry.discover().models


def model_catalogue() -> dict[str, ModelSpec]:
    """Every model the installed plugins register (built-in and entry points), by name;
    plugins blocked by ``VLASKILLS_DISABLE_PLUGINS`` bring none."""
    return dict(_catalogue(os.environ.get("VLASKILLS_DISABLE_PLUGINS", "")))


def _identity(plugin: object) -> object:
    return plugin


def _own_version() -> str:
    try:
        return metadata.version("vlaskills")
    except metadata.PackageNotFoundError:  # running from a source tree
        from ._version import __version__

        return __version__
