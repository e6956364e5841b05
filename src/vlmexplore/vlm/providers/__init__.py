"""VLM providers by name: one client per vendor, built through its own SDK, imported only when asked for.

``gemini`` (google-genai), ``openai`` (any OpenAI-compatible server: OpenAI, vLLM, Ollama, ...),
``anthropic``, and ``replay`` (the answers recorded in an earlier episode, no network). The chat
session (:mod:`vlmexplore.vlm.session`) owns retries, timeouts and records; a provider only turns
one chat history into one request.

Adding a provider
-----------------
1. Create ``vlm/providers/myvendor.py`` with a class that implements the ``Provider`` protocol in
   ``vlm/providers/base.py`` (``name``, ``model``, ``simulated = False``, ``send``, ``check``,
   ``secrets``, ``close``; ``anthropic_api.py`` is the shortest complete example). Its
   ``__init__(cfg: VlmConfig)`` calls ``require_sdk(...)`` before importing the SDK and takes the
   key with ``key_from_env(("MYVENDOR_API_KEY",), "myvendor")``. ``send(history, timeout_s)``
   turns the ``Turn`` list (``TextPart`` / ``ImagePart``) into the SDK's messages and returns a
   ``Reply``, mapping every failure to a :mod:`vlmexplore.vlm.chat` error (``error_for_status`` for
   HTTP codes); it never retries and never puts the key in a message.
2. Register it with one line in ``PROVIDERS`` below::

       "myvendor": "vlmexplore.vlm.providers.myvendor:MyVendorProvider",

   ``--selector vlm --vlm-provider myvendor`` then works in ``explore`` and ``ros`` (in ``bench``:
   ``--set vlm.provider=myvendor``).
3. Test it against the fake HTTP server in ``tests/fakes/servers.py`` (``tests/test_vlm_providers.py``
   shows replies, faults and timeouts), with the SDK pointed at it through ``vlm.base_url``, and
   add the SDK to the ``vlm`` extra in pyproject.toml.
"""

from __future__ import annotations

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.loader import load_attr
from vlmexplore.util.suggest import unknown_name
from vlmexplore.vlm.providers.base import Provider, ProviderSetupError, check_base_url

PROVIDERS: dict[str, str] = {
    "gemini": "vlmexplore.vlm.providers.gemini:GeminiProvider",
    "openai": "vlmexplore.vlm.providers.openai_api:OpenAIProvider",
    "anthropic": "vlmexplore.vlm.providers.anthropic_api:AnthropicProvider",
    "replay": "vlmexplore.vlm.providers.replay:ReplayProvider",
}


def make_provider(cfg: VlmConfig) -> Provider:
    """The provider ``cfg.provider``; a missing SDK or key is a one-line :class:`ProviderSetupError`."""
    if cfg.provider not in PROVIDERS:
        raise ProviderSetupError(unknown_name("VLM provider", cfg.provider, PROVIDERS, sort=False))
    if cfg.timeout_s <= 0:
        raise ProviderSetupError(f"vlm.timeout_s must be positive, got {cfg.timeout_s}")
    if cfg.max_attempts < 1:
        raise ProviderSetupError(f"vlm.max_attempts must be at least 1, got {cfg.max_attempts}")
    check_base_url(cfg.base_url)
    provider: Provider = load_attr(PROVIDERS[cfg.provider])(cfg)
    return provider


__all__ = ["PROVIDERS", "Provider", "ProviderSetupError", "make_provider"]
