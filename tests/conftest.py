"""Fixtures for every test. Shared helpers live in ``tests/fakes/``: hand-made worlds and
frontiers (``fakes.worlds``), a scripted robot (``fakes.robot``), fake VLM servers
(``fakes.servers``) and decision contexts (``fakes.vlmctx``)."""

from __future__ import annotations

import os

import pytest

PROVIDER_ENV_PREFIXES = ("GOOGLE_", "GEMINI_", "OPENAI_", "ANTHROPIC_")


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """No real key or endpoint from the developer's shell can leak into a test (or a command it runs)."""
    for k in list(os.environ):
        if k.startswith(PROVIDER_ENV_PREFIXES):
            monkeypatch.delenv(k, raising=False)
