"""What every provider implements, and the checks made before an episode starts."""

from __future__ import annotations

import importlib
import os
import urllib.parse
from typing import Protocol, runtime_checkable

from vlmexplore.core.errors import UserError
from vlmexplore.util.redact import redact
from vlmexplore.util.text import shorten
from vlmexplore.vlm.chat import (
    AuthError,
    ClientError,
    ProviderError,
    RateLimited,
    Reply,
    ServerError,
    Turn,
    parse_retry_after,
)


class ProviderSetupError(UserError):
    """A provider that cannot start (missing SDK, missing key, bad replay file): one line."""


@runtime_checkable
class Provider(Protocol):
    name: str
    model: str
    simulated: bool  # True: no real waiting (replay); backoff delays are counted, not slept

    def send(self, history: list[Turn], timeout_s: float) -> Reply:
        """Send the whole chat (ending with a user turn); return the model's reply or raise a
        :class:`~vlmexplore.vlm.chat.ProviderError`. No retries here: the session retries."""
        ...

    def secrets(self) -> list[str]:
        """Strings that must never be written anywhere (the API key, credentials in the base URL)."""
        ...

    def check(self, timeout_s: float) -> list[str]:
        """One cheap request (a model list or lookup) that proves the server answers, takes the key
        and serves the model; returns the models it lists (may be empty). Raises a
        :class:`~vlmexplore.vlm.chat.ProviderError` (:class:`~vlmexplore.vlm.chat.ModelNotFound` for
        an unknown model)."""
        ...

    def close(self) -> None: ...


def check_base_url(url: str) -> None:
    """``vlm.base_url`` must be empty or an http(s) URL with a host (one line otherwise)."""
    if not url:
        return
    shown = shorten(redact(url), 80)
    try:
        parts = urllib.parse.urlsplit(url)
        ok = parts.scheme in ("http", "https") and bool(parts.hostname)
        _ = parts.port  # a port that is not a number raises here
    except ValueError:
        ok = False
    if not ok:
        raise ProviderSetupError(f"--vlm-base-url must be an http:// or https:// URL with a host, got {shown!r}")


def split_query(url: str) -> tuple[str, dict[str, str]]:
    """``url`` without its query string, and the query's parameters (for SDKs that take them apart:
    a key some gateways want as ``?api_key=...`` is then sent on every request)."""
    parts = urllib.parse.urlsplit(url)
    if not parts.query:
        return url, {}
    return urllib.parse.urlunsplit(parts._replace(query="")), dict(urllib.parse.parse_qsl(parts.query))


def shown_url(url: str) -> str:
    """The base URL as it may be shown: credentials masked, cut to one short line."""
    return shorten(redact(url), 80)


def require_sdk(module: str, extra_hint: str) -> None:
    try:
        importlib.import_module(module)
    except ImportError:
        raise ProviderSetupError(
            f"the {extra_hint} provider needs the '{module}' package: pip install 'vlmexplore[vlm]'"
        ) from None


def key_from_env(names: tuple[str, ...], provider: str, required: bool = True) -> str:
    for n in names:
        v = os.environ.get(n, "").strip()
        if v:
            return v
    if required:
        raise ProviderSetupError(f"the {provider} provider needs an API key: set {' or '.join(names)}")
    return ""


def elapsed_error_message(exc: BaseException, secrets: list[str]) -> str:
    """A one-line, key-free description of an SDK exception."""
    msg = str(exc).replace("\n", " ").strip() or exc.__class__.__name__
    return redact(f"{exc.__class__.__name__}: {msg}", secrets)[:300]


def error_for_status(code: int, msg: str, retry_after: str | None, latency: float) -> ProviderError:
    """The typed error for an HTTP status, the same rule for every vendor: 429 rate limited
    (honouring Retry-After), 401/403 auth, 408 and 5xx (Anthropic's 529 too) retryable server
    errors, anything else a client error."""
    err: ProviderError
    if code == 429:
        err = RateLimited(msg, parse_retry_after(retry_after), latency)
    elif code in (401, 403):
        err = AuthError(msg, latency)
    elif code >= 500 or code == 408:
        err = ServerError(msg, latency)
    else:
        err = ClientError(msg, latency)
    err.status = code
    return err
