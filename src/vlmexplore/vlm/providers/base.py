"""What every provider implements, and the checks made before an episode starts."""

from __future__ import annotations

import importlib
import os
from typing import Protocol, runtime_checkable

from vlmexplore.core.errors import UserError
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
        """Strings that must never be written anywhere (the API key)."""
        ...

    def close(self) -> None: ...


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
    from vlmexplore.vlm.chat import scrub

    msg = str(exc).replace("\n", " ").strip() or exc.__class__.__name__
    return scrub(f"{exc.__class__.__name__}: {msg}"[:300], secrets)


def error_for_status(code: int, msg: str, retry_after: str | None, latency: float) -> ProviderError:
    """The typed error for an HTTP status, the same rule for every vendor: 429 rate limited
    (honouring Retry-After), 401/403 auth, 408 and 5xx (Anthropic's 529 too) retryable server
    errors, anything else a client error."""
    if code == 429:
        return RateLimited(msg, parse_retry_after(retry_after), latency)
    if code in (401, 403):
        return AuthError(msg, latency)
    if code >= 500 or code == 408:
        return ServerError(msg, latency)
    return ClientError(msg, latency)
