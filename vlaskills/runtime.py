"""The perception runtime: one config, one registry, one backend per role, built lazily."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .backends import Detector, Role, Segmenter, TextMatcher, Verifier
from .config import Config, load_config
from .models import ModelStore, default_cache_dir
from .plugins import Registry

__all__ = ["Perception"]


class Perception:
    """What every skill needs: config, backends by role, the model store.

    Construction validates every role's backend name and parameters (so a
    typo in ``--set`` fails before any model loads) but builds nothing heavy;
    a backend is created on first use and loads its weights on ``load()``.
    """

    def __init__(
        self,
        config: Config | None = None,
        registry: Registry | None = None,
        models: ModelStore | None = None,
    ) -> None:
        self.config = config or Config()
        self.registry = registry or Registry.discover()
        self.models = models or ModelStore(
            default_cache_dir(self.config.model_cache), self.registry.models or None
        )
        self._backends: dict[Role, Any] = {}
        for role in Role:
            self.registry.params_for(role, self.config.role(role.value))

    @classmethod
    def from_config(
        cls, path: str | Path | None = None, overrides: Iterable[str] = ()
    ) -> Perception:
        return cls(load_config(path, overrides))

    def derive(self, config: Config) -> Perception:
        """A runtime for ``config`` that shares the loaded backends of unchanged roles.

        Cheap: a retry with a relaxed threshold or another segmenter reuses the
        detector already in memory.
        """
        derived = Perception(config, self.registry, self.models)
        for role, backend in self._backends.items():
            if config.role(role.value) == self.config.role(role.value):
                derived._backends[role] = backend
        return derived

    def backend(self, role: Role | str) -> Any:
        role = Role(role)
        if role not in self._backends:
            self._backends[role] = self.registry.create(
                role, self.config.role(role.value), self.models
            )
        return self._backends[role]

    def backends_in_use(self) -> list[tuple[Role, str]]:
        """(role, backend name) of every backend the config selects, members of a
        composite backend (``fusion``) included: what ``capabilities`` lists models for."""
        used = []
        for role in Role:
            used.append((role, self.config.role(role.value).backend))
            members = getattr(self.backend(role), "members", ())
            used.extend((role, name) for name, _ in members)
        return used

    def backend_named(self, role: Role | str, name: str) -> Any:
        """A backend other than the configured one, with its default parameters (fallbacks)."""
        from .config import RoleConfig

        return self.registry.create(role, RoleConfig(name), self.models)

    @property
    def detector(self) -> Detector:
        backend: Detector = self.backend(Role.DETECTOR)
        return backend

    @property
    def segmenter(self) -> Segmenter:
        backend: Segmenter = self.backend(Role.SEGMENTER)
        return backend

    @property
    def text_matcher(self) -> TextMatcher:
        backend: TextMatcher = self.backend(Role.TEXT_MATCHER)
        return backend

    @property
    def verifier(self) -> Verifier:
        backend: Verifier = self.backend(Role.VERIFIER)
        return backend
