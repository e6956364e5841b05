"""VLM providers by name: one client per vendor, built through its own SDK, imported only when asked for.

:data:`PROVIDERS` is the one list of provider names: ``make_provider`` builds from it, the
``--vlm-provider`` help is made from it (:func:`provider_help`), docs/vlm.md's table lists the
same names (a test checks), and the test server (``tests/fakes/servers.py``) speaks the wire
protocol each entry names. ``gemini`` (google-genai), ``openai`` (any OpenAI-compatible server:
OpenAI, vLLM, Ollama, llama.cpp, ...), ``anthropic``, and ``replay`` (the answers recorded in an
earlier episode, no network). The chat session (:mod:`vlmexplore.vlm.session`) owns retries,
timeouts and records; a provider only turns one chat history into one request.

Adding a provider
-----------------
1. Create ``vlm/providers/myvendor.py`` with a subclass of ``SdkProvider``
   (``vlm/providers/base.py``), which holds the key, the HTTP client every SDK must be given
   (total deadline, one origin, reply size cap), the secrets, ``close`` and the mapping of
   transport errors. Set ``name``, ``sdk_module``, ``KEY_VARS``, ``DEFAULT_MODEL`` and
   ``check_request``; in ``__init__`` call ``super().__init__(cfg)``, then build the SDK client with
   ``http_client=self.http_client`` and add it to ``self._closables``. Implement ``send(history,
   timeout_s)`` (the ``Turn`` list of ``TextPart`` / ``ImagePart`` into the SDK's messages: wrap the
   SDK call in ``self.request(...)`` and the reading of its answer in ``self.reading(...)``),
   ``check(timeout_s)`` (one cheap request) and ``_map_sdk`` (the SDK's exception classes to
   :mod:`vlmexplore.vlm.chat` errors, ``error_for_status`` for HTTP codes). ``anthropic_api.py``
   is the shortest complete example. A provider never retries and never puts the key in a message.
2. Register it with one line in ``PROVIDERS`` below::

       "myvendor": Entry("vlmexplore.vlm.providers.myvendor:MyVendorProvider", "myvendor"),

   ``--selector vlm --vlm-provider myvendor`` then works in ``explore``, ``ros`` and ``decisions
   score`` (in ``bench``: ``--set vlm.provider=myvendor``), and its help lists it.
3. Teach the fake server in ``tests/fakes/servers.py`` the wire protocol (the second field) and
   test against it (``tests/test_vlm_providers.py`` runs every case for every protocol of the
   registry), add a row to docs/vlm.md's table, and add the SDK to the ``vlm`` extra in
   pyproject.toml.
"""

from __future__ import annotations

from typing import NamedTuple

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.loader import load_attr
from vlmexplore.util.suggest import unknown_name
from vlmexplore.vlm.providers.base import Provider, ProviderSetupError, SdkProvider, check_base_url


class Entry(NamedTuple):
    target: str  # "module:Class" of the provider
    protocol: str  # the wire protocol it speaks ("" for none: replay), which the test server answers


PROVIDERS: dict[str, Entry] = {
    "gemini": Entry("vlmexplore.vlm.providers.gemini:GeminiProvider", "gemini"),
    "openai": Entry("vlmexplore.vlm.providers.openai_api:OpenAIProvider", "openai"),
    "anthropic": Entry("vlmexplore.vlm.providers.anthropic_api:AnthropicProvider", "anthropic"),
    "replay": Entry("vlmexplore.vlm.providers.replay:ReplayProvider", ""),
}


def provider_help(extra: str = "") -> str:
    """The help of ``--vlm-provider``: the registered names."""
    names = list(PROVIDERS)
    return f"{', '.join(names[:-1])} or {names[-1]}" + (f" ({extra})" if extra else "")


def make_provider(cfg: VlmConfig) -> Provider:
    """The provider ``cfg.provider``; a missing SDK or key is a one-line :class:`ProviderSetupError`."""
    if cfg.provider not in PROVIDERS:
        raise ProviderSetupError(unknown_name("VLM provider", cfg.provider, PROVIDERS, sort=False))
    if cfg.timeout_s <= 0:
        raise ProviderSetupError(f"vlm.timeout_s must be positive, got {cfg.timeout_s}")
    if cfg.max_attempts < 1:
        raise ProviderSetupError(f"vlm.max_attempts must be at least 1, got {cfg.max_attempts}")
    check_base_url(cfg.base_url)
    provider: Provider = load_attr(PROVIDERS[cfg.provider].target)(cfg)
    return provider


__all__ = ["PROVIDERS", "Entry", "Provider", "ProviderSetupError", "SdkProvider", "make_provider", "provider_help"]
