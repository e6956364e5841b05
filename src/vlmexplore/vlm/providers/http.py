"""The HTTP client every provider SDK is given: each request has a total deadline.

The SDKs' own timeouts bound each network operation (a connect, one read). A server that sends
one byte a second never trips them, so a request with a 5 s timeout could last minutes. Here every
socket operation of a request is bounded by what is left of the provider's
:func:`~vlmexplore.vlm.providers.deadline.deadline`, and one that starts after it passed raises the
transport's timeout error, which each SDK maps to its own timeout exception: connecting, sending,
the headers and every byte of the body all count against the one deadline.

Two more rules hold for every provider, here in one place:

- **Credentials go only to the host the user named.** Every request is checked against the origin
  (scheme, host, port) of ``vlm.base_url`` (or, without one, of the first request: the vendor's
  API). A redirect to another origin is not followed: the request is not sent, and the provider
  sees :class:`OtherHost` (a one-line :class:`~vlmexplore.vlm.chat.Redirected`), so no header that
  carries a key (``Authorization``, ``x-api-key``, ``x-goog-api-key``) reaches it. Redirects on the
  same origin are followed.
- **A reply has a size cap** (``vlm.max_reply_bytes``), counted on the bytes as they arrive, for a
  whole body and for a stream alike: a ``Content-Length`` above it, or the byte past it, ends the
  request with :class:`TooLarge` (a :class:`~vlmexplore.vlm.chat.BadReply`), and nothing of the
  body is kept. Replies are asked uncompressed (``Accept-Encoding: identity``) and a compressed one
  is refused, so the cap bounds what is decoded too.

Proxies from the environment (``HTTPS_PROXY``, ``NO_PROXY``...) are honoured, as the SDKs' default
clients do. Imported only once an SDK (which brings httpx) is known to be installed.
"""

from __future__ import annotations

import urllib.parse
import urllib.request
from collections.abc import Iterable
from typing import Any

import httpcore2
import httpx2

from vlmexplore.util.printable import printable
from vlmexplore.util.redact import redact
from vlmexplore.util.text import shorten
from vlmexplore.vlm.chat import BadReply, ProviderError, Redirected
from vlmexplore.vlm.providers.deadline import remaining

DEFAULT_MAX_REPLY_BYTES = 1_000_000


class GuardError(httpx2.TransportError):
    """A request this client refuses to make or finish; :meth:`error` is the provider's typed error.
    A transport error, so that each SDK treats it as one (and keeps it as the cause)."""

    def error(self, latency_s: float) -> ProviderError:
        raise NotImplementedError


class OtherHost(GuardError):
    def __init__(self, named: str, target: str) -> None:
        self.named, self.target = named, target
        super().__init__(f"the server redirected to another host ({target}); not followed, so the key stays with "
                         f"{named}: point --vlm-base-url at that host if it is the right one")

    def error(self, latency_s: float) -> ProviderError:
        err = Redirected(str(self), latency_s)
        err.status = 0
        return err


class TooLarge(GuardError):
    def __init__(self, cap: int, what: str) -> None:
        super().__init__(f"reply {what} over vlm.max_reply_bytes ({cap} bytes); its body was dropped")

    def error(self, latency_s: float) -> ProviderError:
        return BadReply(str(self), latency_s)


def guard_error(exc: BaseException | None, latency_s: float) -> ProviderError | None:
    """The typed error of a :class:`GuardError` anywhere in ``exc``'s chain of causes, else None."""
    seen = 0
    while exc is not None and seen < 20:
        if isinstance(exc, GuardError):
            return exc.error(latency_s)
        exc = exc.__cause__ or exc.__context__
        seen += 1
    return None


def _origin(url: httpx2.URL) -> tuple[str, str, int | None]:
    default = {"http": 80, "https": 443}.get(url.scheme)
    return url.scheme, (url.host or "").lower(), url.port or default


def _shown(url: httpx2.URL) -> str:
    return shorten(printable(redact(str(url.copy_with(query=None, fragment=None)))), 80)


class _Capped(httpx2.SyncByteStream):
    """The body of a reply, cut off with :class:`TooLarge` at the byte past ``cap``."""

    def __init__(self, inner: Any, cap: int) -> None:
        self._inner, self._cap = inner, cap

    def __iter__(self) -> Any:
        n = 0
        for chunk in self._inner:
            n += len(chunk)
            if n > self._cap:
                raise TooLarge(self._cap, "body")
            yield chunk

    def close(self) -> None:
        self._inner.close()


def _bounded(timeout: float | None, exc: type[Exception]) -> float | None:
    """``timeout`` cut to what is left of the deadline; ``exc`` when nothing is left."""
    left = remaining()
    if left is None:
        return timeout
    if left <= 0:
        raise exc("the request's total time limit (vlm.timeout_s) ran out")
    return left if timeout is None else min(timeout, left)


class _Stream(httpcore2.NetworkStream):
    def __init__(self, inner: httpcore2.NetworkStream) -> None:
        self._inner = inner

    def read(self, max_bytes: int, timeout: float | None = None) -> bytes:
        return self._inner.read(max_bytes, _bounded(timeout, httpcore2.ReadTimeout))

    def write(self, buffer: bytes, timeout: float | None = None) -> None:
        self._inner.write(buffer, _bounded(timeout, httpcore2.WriteTimeout))

    def close(self) -> None:
        self._inner.close()

    def start_tls(self, ssl_context: Any, server_hostname: str | None = None,
                  timeout: float | None = None) -> httpcore2.NetworkStream:
        inner = self._inner.start_tls(ssl_context, server_hostname, _bounded(timeout, httpcore2.ConnectTimeout))
        return _Stream(inner)

    def get_extra_info(self, info: str) -> Any:
        return self._inner.get_extra_info(info)


class _Backend(httpcore2.NetworkBackend):
    def __init__(self, inner: httpcore2.NetworkBackend) -> None:
        self._inner = inner

    def connect_tcp(self, host: str, port: int, timeout: float | None = None, local_address: str | None = None,
                    socket_options: Iterable[Any] | None = None) -> httpcore2.NetworkStream:
        return _Stream(self._inner.connect_tcp(host, port, _bounded(timeout, httpcore2.ConnectTimeout),
                                               local_address, socket_options))

    def connect_unix_socket(self, path: str, timeout: float | None = None,
                            socket_options: Iterable[Any] | None = None) -> httpcore2.NetworkStream:
        return _Stream(self._inner.connect_unix_socket(path, _bounded(timeout, httpcore2.ConnectTimeout),
                                                       socket_options))

    def sleep(self, seconds: float) -> None:
        self._inner.sleep(seconds)


class DeadlineTransport(httpx2.HTTPTransport):
    """httpx's transport with every socket operation bounded by :func:`deadline`, requests only to
    one origin, and replies of at most ``max_reply_bytes``."""

    def __init__(self, base_url: str = "", max_reply_bytes: int = DEFAULT_MAX_REPLY_BYTES, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        pool = self._pool  # httpx keeps its connection pool here; its network backend makes the sockets
        pool._network_backend = _Backend(pool._network_backend)
        self._origin = _origin(httpx2.URL(base_url)) if base_url else None
        self._named = _shown(httpx2.URL(base_url)) if base_url else ""
        self._cap = max_reply_bytes

    def drop_connections(self) -> None:
        """Close every pooled connection (the next request opens a new one): for a server that
        closes a connection it said it would keep alive."""
        self._pool.close()

    def handle_request(self, request: httpx2.Request) -> httpx2.Response:
        origin = _origin(request.url)
        if self._origin is None:
            self._origin, self._named = origin, _shown(request.url)
        elif origin != self._origin:
            raise OtherHost(self._named, _shown(request.url))
        request.headers["Accept-Encoding"] = "identity"
        response = super().handle_request(request)
        length = response.headers.get("content-length", "").strip()
        encoding = response.headers.get("content-encoding", "identity").strip().lower()
        if encoding not in ("", "identity"):
            response.close()
            raise TooLarge(self._cap, f"compressed ({shorten(printable(encoding), 20)}), so of unknown size,")
        if length.isdigit() and int(length) > self._cap:
            response.close()
            raise TooLarge(self._cap, f"of {length} bytes")
        response.stream = _Capped(response.stream, self._cap)
        return response


def _env_proxy(base_url: str) -> str | None:
    url = urllib.parse.urlsplit(base_url or "https://api.invalid")
    host = url.hostname or ""
    proxies = urllib.request.getproxies()
    if not proxies or (host and urllib.request.proxy_bypass(host)):
        return None
    return proxies.get(url.scheme or "https") or proxies.get("all")


def drop_connections(client: httpx2.Client) -> None:
    """:meth:`DeadlineTransport.drop_connections` of ``client``'s transport."""
    transport = getattr(client, "_transport", None)
    if isinstance(transport, DeadlineTransport):
        transport.drop_connections()


def deadline_client(base_url: str, timeout_s: float,
                    max_reply_bytes: int = DEFAULT_MAX_REPLY_BYTES) -> httpx2.Client:
    """An httpx client for a provider SDK (``http_client=``): per-operation timeout ``timeout_s``,
    a total deadline per request inside ``deadline()``, requests to one origin only, replies of at
    most ``max_reply_bytes``."""
    transport = DeadlineTransport(base_url=base_url, max_reply_bytes=max_reply_bytes, proxy=_env_proxy(base_url))
    return httpx2.Client(transport=transport, timeout=timeout_s, follow_redirects=True)
