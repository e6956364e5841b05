"""Environment hygiene: no provider key or endpoint from the developer's shell reaches a test."""

from __future__ import annotations

import os

import pytest

PROVIDER_ENV_PREFIXES = ("GOOGLE_", "GEMINI_", "OPENAI_", "ANTHROPIC_")


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """Remove every provider variable (keys, endpoints) for the test and any command it runs."""
    for k in list(os.environ):
        if k.startswith(PROVIDER_ENV_PREFIXES):
            monkeypatch.delenv(k, raising=False)
