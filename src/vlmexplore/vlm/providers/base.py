"""What every provider implements (:class:`Provider`), the base the SDK providers share
(:class:`SdkProvider`), and the checks made before an episode starts."""

from __future__ import annotations

import importlib
import os
import re
import time
import urllib.parse
from collections.abc import Callable
from typing import Any, ClassVar, Protocol, TypeVar, runtime_checkable

from vlmexplore.core.config import VlmConfig
from vlmexplore.core.errors import UserError
from vlmexplore.util.printable import printable
from vlmexplore.util.redact import redact, url_secrets
from vlmexplore.util.text import shorten
from vlmexplore.vlm.chat import (
    AuthError,
    BadReply,
    ClientError,
    ContextOverflow,
    ImagePart,
    NetworkError,
    ProviderError,
    ProviderTimeout,
    RateLimited,
    Reply,
    ServerError,
    TextPart,
    Turn,
    parse_retry_after,
)
from vlmexplore.vlm.providers.deadline import deadline

T = TypeVar("T")


class ProviderSetupError(UserError):
    """A provider that cannot start (missing SDK, missing key, bad replay file): one line."""


@runtime_checkable
class Provider(Protocol):
    name: str
    model: str  # the model asked for; once a request or the check has named it, the model actually used
    simulated: bool  # True: no real waiting (replay); backoff delays are counted, not slept
    key_vars: tuple[str, ...]  # the environment variables the key is read from (named in messages)
    has_key: bool  # a key was found (False: a local server that needs none, or replay)
    check_request: str  # what check() asks, for messages: "GET /v1/models"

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
    """A one-line, key-free description of an SDK exception, with no control character (it may
    quote a server's text, and is shown on a terminal)."""
    msg = printable(str(exc)[:2000]).strip() or exc.__class__.__name__
    return redact(f"{exc.__class__.__name__}: {msg}", secrets)[:300]


# What servers say when a request is longer than the model's context: OpenAI and vLLM ("maximum
# context length is 4096 tokens"), llama.cpp ("exceed context window", "exceeds the available
# context size"), Anthropic ("prompt is too long"), Gemini ("input token count ... exceeds the
# maximum number of tokens").
_CONTEXT = re.compile(r"(?i)context[ _](length|window|size)|maximum context|prompt is too long|"
                      r"exceeds? the maximum number of tokens|too many (input )?tokens")


def error_for_status(code: int, msg: str, retry_after: str | None, latency: float) -> ProviderError:
    """The typed error for an HTTP status, the same rule for every vendor: 429 rate limited
    (honouring Retry-After), 401/403 auth, 408 and 5xx (Anthropic's 529 too) retryable server
    errors, a 400 or 413 that says the context is exceeded a context overflow, anything else a
    client error."""
    err: ProviderError
    if code == 429:
        err = RateLimited(msg, parse_retry_after(retry_after), latency)
    elif code in (401, 403):
        err = AuthError(msg, latency)
    elif code >= 500 or code == 408:
        err = ServerError(msg, latency)
    elif code in (400, 413) and _CONTEXT.search(msg):
        err = ContextOverflow(msg, latency)
    else:
        err = ClientError(msg, latency)
    err.status = code
    return err


def turn_content(turn: Turn, image_block: Callable[[ImagePart], dict[str, Any]]) -> str | list[dict[str, Any]]:
    """A user turn's content as the OpenAI and Anthropic APIs take it: one string when it is text
    only (the chat formats built into local servers keep only string content), else its text and
    image blocks (``image_block``, the vendor's) in order."""
    if not turn.n_images:
        return turn.text
    return [{"type": "text", "text": p.text} if isinstance(p, TextPart) else image_block(p)
            for p in turn.parts if isinstance(p, (TextPart, ImagePart))]


# Failures of reading a reply whose JSON has the wrong shape (a list where an object goes, a number
# where text goes, a field missing): a bad reply, not a crash of the selector.
SHAPE_ERRORS = (AttributeError, TypeError, KeyError, IndexError, ValueError)


class SdkProvider:
    """The shared part of the providers that go through a vendor SDK: the key, the HTTP client
    (total deadline, one origin, size cap: :mod:`vlmexplore.vlm.providers.http`), the model, the
    secrets, closing, and mapping an SDK's exceptions to the typed errors.

    A subclass sets ``name``, ``sdk_module`` (the import that must work), ``KEY_VARS``,
    ``DEFAULT_MODEL`` and ``check_request``, builds its SDK client in ``__init__`` after
    ``super().__init__(cfg)`` (with ``http_client=self.http_client``), and implements ``send``,
    ``check`` and ``_map_sdk`` (the vendor's own exception classes; return None for the rest).
    ``self.request(fn)`` runs one SDK call under the request's deadline and maps what it raises;
    ``self.reading(fn, latency)`` reads a reply, a wrong shape becoming a :class:`BadReply`."""

    name: ClassVar[str] = ""
    sdk_module: ClassVar[str] = ""
    KEY_VARS: ClassVar[tuple[str, ...]] = ()
    DEFAULT_MODEL: ClassVar[str] = ""
    simulated = False
    check_request = "the check request"

    def __init__(self, cfg: VlmConfig, key_required: bool = True) -> None:
        require_sdk(self.sdk_module, self.name)
        from vlmexplore.vlm.providers.http import deadline_client

        self.cfg = cfg
        self.key = key_from_env(self.KEY_VARS, self.name, required=key_required)
        self.key_vars = self.KEY_VARS
        self.has_key = bool(self.key)
        self.model = cfg.model or self.DEFAULT_MODEL
        self.http_client = deadline_client(cfg.base_url, cfg.timeout_s, cfg.max_reply_bytes)
        self._closables: list[Any] = [self.http_client]

    def secrets(self) -> list[str]:
        return ([self.key] if self.key else []) + url_secrets(self.cfg.base_url)

    def request(self, fn: Callable[[], T], timeout_s: float) -> tuple[T, float]:
        """``fn()`` (one SDK call) within ``timeout_s`` in all; returns (its value, seconds taken),
        or raises the typed error of what went wrong."""
        t0 = time.monotonic()
        try:
            with deadline(timeout_s):
                value = fn()
        except Exception as exc:  # noqa: BLE001 - mapped to typed errors
            raise self.map_error(exc, time.monotonic() - t0) from None
        return value, time.monotonic() - t0

    def reading(self, fn: Callable[[], Reply], latency: float) -> Reply:
        """``fn()`` reads the SDK's reply object into a :class:`Reply`; a reply of the wrong shape
        (HTML where JSON goes, a number where a list goes) is a :class:`BadReply`."""
        try:
            return fn()
        except ProviderError:
            raise
        except SHAPE_ERRORS as exc:
            raise BadReply(f"the reply is not a {self.name} answer ({type(exc).__name__}: "
                           f"{shorten(printable(str(exc)), 80)})", latency) from None

    def map_error(self, exc: BaseException, latency: float) -> ProviderError:
        """The typed error for an exception of a request: the HTTP client's own refusals (another
        host, a reply too large), the vendor's classes (``_map_sdk``), then transport errors by name."""
        from vlmexplore.vlm.providers.http import guard_error

        if isinstance(exc, ProviderError):
            return exc
        guarded = guard_error(exc, latency)
        if guarded is not None:
            return guarded
        msg = elapsed_error_message(exc, self.secrets())
        mapped = self._map_sdk(exc, msg, latency)
        if mapped is not None:
            return mapped
        name = exc.__class__.__name__
        if "Timeout" in name:
            return ProviderTimeout(msg, latency)
        if isinstance(exc, OSError) or any(k in name for k in ("Connect", "Network", "Transport", "Protocol", "Read")):
            return NetworkError(msg, latency)
        if isinstance(exc, SHAPE_ERRORS) or "Decode" in name or "Validation" in name:
            return BadReply(f"the reply is not a {self.name} answer ({msg})", latency)
        return ProviderError(msg, latency)

    def _map_sdk(self, exc: BaseException, msg: str, latency: float) -> ProviderError | None:
        return None

    def close(self) -> None:
        for c in self._closables:  # the SDK may leave a client it was given open
            try:
                c.close()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
