"""The check a VLM run makes before its episode: is the provider there, does it take the key,
does it serve the model?

:func:`check` makes one cheap request (OpenAI-compatible: ``GET /models`` and the model must be
listed; Gemini: ``models.get``; Anthropic: ``GET /v1/models/{model}``; replay: none, its record
was read when the provider was built). A failure is a one-line
:class:`~vlmexplore.vlm.providers.base.ProviderSetupError` (exit 2) that names what to fix:

- an unreachable server or a timeout: ``--vlm-base-url`` (or the network, for a vendor's API);
- an unknown model: ``--vlm-model``, with the models the server lists;
- a refused key: the environment variable the key came from.

A failure later, during the episode, is handled by ``vlm.on_error``.
"""

from __future__ import annotations

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.redact import redact
from vlmexplore.util.text import shorten
from vlmexplore.vlm.chat import (
    AuthError,
    ModelNotFound,
    NetworkError,
    ProviderError,
    ProviderTimeout,
    RateLimited,
)
from vlmexplore.vlm.providers import Provider, make_provider
from vlmexplore.vlm.providers.base import ProviderSetupError, shown_url

CHECK_TIMEOUT_S = 20.0  # at most this long for the check, whatever vlm.timeout_s says


def _where(vcfg: VlmConfig, provider: Provider) -> str:
    return f"the VLM server at {shown_url(vcfg.base_url)}" if vcfg.base_url else f"the {provider.name} API"


def _key_hint(provider: Provider) -> str:
    names = tuple(getattr(provider, "key_vars", ()))
    return " or ".join(names) if names else "the provider's API key variable"


def _looks_like_bad_key(err: ProviderError) -> bool:
    text = str(err).lower()
    return err.status == 400 and ("api key" in text or "api_key" in text)  # Gemini answers a bad key with 400


def explain(err: ProviderError, vcfg: VlmConfig, provider: Provider, listed: list[str] | None = None) -> str:
    """The one-line message for a failed check, naming the flag or variable to fix."""
    where = _where(vcfg, provider)
    detail = shorten(redact(str(err), provider.secrets()), 160)
    if isinstance(err, ModelNotFound):
        model = provider.model or vcfg.model
        if not model:
            return f"{where} lists no model; name one with --vlm-model"
        shown = f"; it lists: {', '.join(listed[:8])}{', ...' if len(listed) > 8 else ''}" if listed else ""
        return f"model {model!r} is not available from {where}: check --vlm-model{shown}"
    if isinstance(err, AuthError) or _looks_like_bad_key(err):
        if not getattr(provider, "has_key", True):
            return f"{where} wants an API key: set {_key_hint(provider)} ({detail})"
        return f"{where} refused the API key from {_key_hint(provider)} ({detail})"
    if isinstance(err, (NetworkError, ProviderTimeout)):
        if vcfg.base_url:
            return f"cannot reach {where}: check --vlm-base-url and that the server is running ({detail})"
        return f"cannot reach {where}: check the network, or point --vlm-base-url at a server ({detail})"
    return (f"{where} failed the check request ({err.kind}{f' {err.status}' if err.status else ''}): {detail}; "
            "check --vlm-base-url and --vlm-model")


def check(vcfg: VlmConfig, provider: Provider | None = None) -> list[str]:
    """Check the provider of ``vcfg`` (or the one given) with one cheap request; returns the models
    it lists. Raises :class:`ProviderSetupError` with one line when the episode cannot work.
    A rate limit (429) passes: the server is there and took the key."""
    own = provider is None
    prov = make_provider(vcfg) if provider is None else provider
    try:
        try:
            check_fn = getattr(prov, "check", None)
            if check_fn is None:  # a provider made outside this package, without a check
                return []
            listed: list[str] = check_fn(min(vcfg.timeout_s, CHECK_TIMEOUT_S))
            return listed
        except RateLimited:
            return []
        except ModelNotFound as err:
            raise ProviderSetupError(explain(err, vcfg, prov, err.listed)) from None
        except ProviderError as err:
            raise ProviderSetupError(explain(err, vcfg, prov)) from None
    finally:
        if own:
            prov.close()

