"""Shared fixtures of the evaluation tests: tiny bundles (tests/evaluate/tinybundles.py), a blob detector."""

from __future__ import annotations

import pytest

from tests.evaluate.tinybundles import Tiny, make_tiny, patch_blob_detector


@pytest.fixture(scope="session")
def tiny(tmp_path_factory) -> Tiny:
    """A tiny data file with a split, a cascade bundle and a peer's bundle trained on it, once per session."""
    return make_tiny(tmp_path_factory.mktemp("tiny-bundles"))


@pytest.fixture
def blob_detector(monkeypatch):
    """The cascade's detector finds the factory's blob (tinybundles.patch_blob_detector)."""
    patch_blob_detector(monkeypatch)
