"""The check a VLM run makes before its episode: is the provider there, does it take the key,
does it serve the model?

:func:`check` makes one cheap request (OpenAI-compatible: ``GET /models`` and the model must be
listed; Gemini: ``models.get``; Anthropic: ``GET /v1/models/{model}``; replay: none, its record
was read when the provider was built). A failure is a one-line
:class:`~vlmexplore.vlm.providers.base.ProviderSetupError` (exit 2) that names what to fix:

- an unreachable server or a timeout: ``--vlm-base-url`` (or the network, for a vendor's API);
- an unknown model: ``--vlm-model``, with the models the server lists;
- a refused key: the environment variable the key came from.

The message says which request failed and why (``GET /models failed (server_error 501): ...``).
An OpenAI-compatible server that cannot list its models (``GET /models`` answers 404, 405 or 501)
passes with one warning when a model is named (``--vlm-model``), since the list is the only thing
missing. ``vlm.check`` (``--vlm-check``) chooses the check: ``models`` (the above), ``vision`` (the
above, then :func:`vlmexplore.vlm.vision.vision_check`: a text-only model fails before the run),
``off`` (no request at all; the first decision finds out), or ``auto`` (the default): ``vision``
with a ``vlm.base_url`` (a server of one's own, where text-only models are common), ``models``
for a vendor's API.

A failure later, during the episode, is handled by ``vlm.on_error``.
"""

from __future__ import annotations

import logging
from dataclasses import replace

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.printable import printable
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
from vlmexplore.vlm.vision import vision_check

log = logging.getLogger(__name__)

CHECK_TIMEOUT_S = 20.0  # at most this long for the check, whatever vlm.timeout_s says
NO_MODEL_LIST = (404, 405, 501)  # what a server without GET /models answers


def _where(vcfg: VlmConfig, provider: Provider) -> str:
    return f"the VLM server at {shown_url(vcfg.base_url)}" if vcfg.base_url else f"the {provider.name} API"


def _key_hint(provider: Provider) -> str:
    names = tuple(getattr(provider, "key_vars", ()))
    return " or ".join(names) if names else "the provider's API key variable"


def _looks_like_bad_key(err: ProviderError) -> bool:
    text = str(err).lower()
    return err.status == 400 and ("api key" in text or "api_key" in text)  # Gemini answers a bad key with 400


def _request(provider: Provider) -> str:
    what = getattr(provider, "check_request", "the check request")
    return what.replace("{model}", provider.model or "MODEL")


def explain(err: ProviderError, vcfg: VlmConfig, provider: Provider, listed: list[str] | None = None) -> str:
    """The one-line message for a failed check, naming the request, why it failed, and the flag or
    variable to fix."""
    where = _where(vcfg, provider)
    detail = shorten(printable(redact(str(err), provider.secrets())), 160)
    if isinstance(err, ModelNotFound):
        model = provider.model or vcfg.model
        if not model:
            return f"{where} lists no model; name one with --vlm-model"
        names = [shorten(printable(m), 60) for m in listed[:8]] if listed else []
        shown = f"; it lists: {', '.join(names)}{', ...' if listed and len(listed) > 8 else ''}" if names else ""
        return f"model {model!r} is not available from {where}: check --vlm-model{shown}"
    if isinstance(err, AuthError) or _looks_like_bad_key(err):
        if not getattr(provider, "has_key", True):
            return f"{where} wants an API key: set {_key_hint(provider)} ({detail})"
        return f"{where} refused the API key from {_key_hint(provider)} ({detail})"
    if isinstance(err, (NetworkError, ProviderTimeout)):
        if vcfg.base_url:
            return f"cannot reach {where}: check --vlm-base-url and that the server is running ({detail})"
        return f"cannot reach {where}: check the network, or point --vlm-base-url at a server ({detail})"
    if err.kind == "redirected":
        return f"{where}: {_request(provider)} was not sent on: {detail}"
    return (f"{where}: {_request(provider)} failed ({err.kind}{f' {err.status}' if err.status else ''}): {detail}; "
            "check --vlm-base-url and --vlm-model, or pass --vlm-check off to skip the check")


def check(vcfg: VlmConfig, provider: Provider | None = None) -> list[str]:
    """Check the provider of ``vcfg`` (or the one given) as ``vcfg.check`` says; returns the models
    it lists. Raises :class:`ProviderSetupError` with one line when the episode cannot work.
    A rate limit (429) passes: the server is there and took the key."""
    mode = check_mode(vcfg)
    if mode == "off":
        log.info("VLM check skipped (vlm.check = off)")
        return []
    own = provider is None
    prov = make_provider(vcfg) if provider is None else provider
    try:
        listed = _models(vcfg, prov)
    finally:
        if own:
            prov.close()
    if mode == "vision" and not prov.simulated:
        seen = vision_check(replace(vcfg, model=prov.model or vcfg.model))
        if not seen.ok:
            raise ProviderSetupError(seen.line + "; --vlm-check models skips this check")
        log.info("%s", seen.line)
    return listed


def check_mode(vcfg: VlmConfig) -> str:
    """``vlm.check`` with ``auto`` resolved: ``vision`` with a base URL, else ``models``."""
    if vcfg.check == "auto":
        return "vision" if vcfg.base_url else "models"
    return vcfg.check


def _models(vcfg: VlmConfig, prov: Provider) -> list[str]:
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
        if err.status in NO_MODEL_LIST and getattr(prov, "lists_models", False):
            why = f"{_request(prov)}: {err.kind} {err.status}"
            if not prov.model:
                raise ProviderSetupError(f"{_where(vcfg, prov)} cannot list its models ({why}): name the model "
                                         "with --vlm-model") from None
            log.warning("%s cannot list its models (%s); going on with --vlm-model %s unchecked",
                        _where(vcfg, prov), why, shorten(printable(prov.model), 60))
            return []
        raise ProviderSetupError(explain(err, vcfg, prov)) from None

