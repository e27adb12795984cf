"""Perception.load_in_background: models load on threads; a failed load still raises."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlaskills.backends import Role
from vlaskills.failures import ModelMissingError
from vlaskills.runtime import Perception


def test_a_background_load_is_waited_for_and_shared_with_derived_runtimes():
    perception = Perception.from_config(None, [])
    perception.load_in_background([Role.SEGMENTER, Role.TEXT_MATCHER])
    thread = perception._loading[Role.SEGMENTER]
    segmenter = perception.backend(Role.SEGMENTER)  # waits for the thread
    assert not thread.is_alive() and segmenter._session is not None
    derived = perception.derive(perception.config)
    assert derived.backend(Role.SEGMENTER) is segmenter


def test_a_failed_background_load_raises_on_use_with_its_fix(tmp_path: Path):
    perception = Perception.from_config(None, [f"model_cache={tmp_path}"])
    perception.load_in_background([Role.SEGMENTER])
    with pytest.raises(ModelMissingError) as info:
        perception.backend(Role.SEGMENTER).load()
    assert "vlaskills models pull u2netp" in info.value.message + repr(info.value.hints)
