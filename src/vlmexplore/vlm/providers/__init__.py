"""Providers by name. Each is built through its vendor SDK, imported only when asked for."""

from __future__ import annotations

import importlib

from vlmexplore.core.config import VlmConfig
from vlmexplore.vlm.providers.base import Provider, ProviderSetupError

PROVIDERS: dict[str, str] = {
    "gemini": "vlmexplore.vlm.providers.gemini:GeminiProvider",
    "openai": "vlmexplore.vlm.providers.openai_api:OpenAIProvider",
    "anthropic": "vlmexplore.vlm.providers.anthropic_api:AnthropicProvider",
    "replay": "vlmexplore.vlm.providers.replay:ReplayProvider",
}


def make_provider(cfg: VlmConfig) -> Provider:
    """The provider ``cfg.provider``; a missing SDK or key is a one-line :class:`ProviderSetupError`."""
    if cfg.provider not in PROVIDERS:
        raise ProviderSetupError(f"unknown VLM provider {cfg.provider!r}; choose from {', '.join(PROVIDERS)}")
    if cfg.timeout_s <= 0:
        raise ProviderSetupError(f"vlm.timeout_s must be positive, got {cfg.timeout_s}")
    if cfg.max_retries < 0:
        raise ProviderSetupError(f"vlm.max_retries must be >= 0, got {cfg.max_retries}")
    module, _, cls = PROVIDERS[cfg.provider].partition(":")
    provider: Provider = getattr(importlib.import_module(module), cls)(cfg)
    return provider


__all__ = ["PROVIDERS", "Provider", "ProviderSetupError", "make_provider"]
