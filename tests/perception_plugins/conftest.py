"""Fixtures for the perception-plugin tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlaskills.models import ModelStore


@pytest.fixture(scope="session")
def minilm_dir(model_store: ModelStore) -> Path:
    """The verified all-MiniLM-L6-v2 folder of the model cache."""
    return model_store.require("all_minilm_l6_v2")
