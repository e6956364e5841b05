"""The provider-neutral chat: turns made of text and PNG image parts, replies, and typed errors."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Literal

from vlmexplore.core.errors import EpisodeStop

Role = Literal["user", "model"]


@dataclass(frozen=True)
class TextPart:
    text: str


@dataclass(frozen=True)
class ImagePart:
    png: bytes
    name: str = ""  # what it shows ("map", "frontier_0"), used for record file names

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.png).hexdigest()


Part = TextPart | ImagePart


@dataclass
class Turn:
    role: Role
    parts: list[Part] = field(default_factory=list)

    @property
    def text(self) -> str:
        return "\n".join(p.text for p in self.parts if isinstance(p, TextPart))

    @property
    def n_images(self) -> int:
        return sum(1 for p in self.parts if isinstance(p, ImagePart))


MAX_TOKENS_COUNT = 10**9  # a token count a server reports above this (or below 0) is not believed


def token_count(value: object) -> int:
    """A token count as a server reported it, if it is believable: an integer in
    0..:data:`MAX_TOKENS_COUNT`; anything else (negative, 10^30, a string, a float) counts as 0."""
    if isinstance(value, bool) or not isinstance(value, int):
        return 0
    return value if 0 <= value <= MAX_TOKENS_COUNT else 0


@dataclass
class Reply:
    text: str
    tokens_in: int = 0
    tokens_out: int = 0
    latency_s: float = 0.0
    model: str = ""
    finish: str = ""

    def __post_init__(self) -> None:
        self.tokens_in = token_count(self.tokens_in)
        self.tokens_out = token_count(self.tokens_out)


# ---- errors -----------------------------------------------------------------------------------


class ProviderError(Exception):
    """A request that did not produce a usable reply. ``kind`` is the short name recorded."""

    kind = "provider_error"
    retryable = False
    status: int | None = None  # the HTTP status, when there was one

    def __init__(self, message: str, latency_s: float = 0.0) -> None:
        super().__init__(message)
        self.latency_s = latency_s


class ProviderTimeout(ProviderError):
    kind = "timeout"
    retryable = True


class NetworkError(ProviderError):
    kind = "network"
    retryable = True


class ServerError(ProviderError):
    kind = "server_error"
    retryable = True


class RateLimited(ProviderError):
    kind = "rate_limited"
    retryable = True

    def __init__(self, message: str, retry_after: float | None = None, latency_s: float = 0.0) -> None:
        super().__init__(message, latency_s)
        self.retry_after = retry_after


class ClientError(ProviderError):
    """The request was rejected (400, 404, ...); sending it again will not help."""

    kind = "client_error"


class Refused(ClientError):
    """The model declined (safety block, refusal)."""

    kind = "refused"


class ModelNotFound(ClientError):
    """The server does not serve the model asked for (``listed``: the models it does list, if known)."""

    kind = "model_not_found"

    def __init__(self, message: str, latency_s: float = 0.0, listed: list[str] | None = None) -> None:
        super().__init__(message, latency_s)
        self.listed = list(listed or [])


class AuthError(ClientError):
    """The key was refused (401/403): no later request can succeed either."""

    kind = "auth"


class Redirected(ClientError):
    """The server redirected to another host (or scheme, or port): not followed, so the key is
    sent only to the host the user named."""

    kind = "redirected"


class ContextOverflow(ClientError):
    """The request is longer than the model's context (a 400 that says so): the session shortens
    the chat and sends it once more."""

    kind = "context_overflow"


class BadReply(ProviderError):
    """A reply that is not an answer of the protocol: HTML, JSON of the wrong types, a stream with
    no event, or more than ``vlm.max_reply_bytes`` (its body is dropped unread). Retried like a
    server error: a proxy's error page is usually passing."""

    kind = "bad_reply"
    retryable = True


class EmptyReply(ProviderError):
    """The model answered with no text: an unreadable reply, or an error retried
    (``vlm.empty_reply``)."""

    kind = "empty"


class VlmError(EpisodeStop):
    """A question the provider never answered, with ``vlm.on_error = stop``: the episode ends with
    termination ``vlm_error`` (the paper's code: the exception left after its retries ended the run)."""

    def __init__(self, message: str) -> None:
        super().__init__("vlm_error", message)


ERROR_TYPES: dict[str, type[ProviderError]] = {
    cls.kind: cls
    for cls in (ProviderError, ProviderTimeout, NetworkError, ServerError, RateLimited, ClientError, Refused,
                ModelNotFound, AuthError, Redirected, ContextOverflow, BadReply, EmptyReply)
}


def parse_retry_after(value: str | None) -> float | None:
    """Seconds from a Retry-After header (delta-seconds; an HTTP date is read too)."""
    if not value:
        return None
    value = value.strip()
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        import email.utils
        import time

        when = email.utils.parsedate_to_datetime(value)
        return max(0.0, when.timestamp() - time.time())
    except (TypeError, ValueError, IndexError, OverflowError):
        return None
