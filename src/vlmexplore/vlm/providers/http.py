"""The HTTP client every provider SDK is given: each request has a total deadline.

The SDKs' own timeouts bound each network operation (a connect, one read). A server that sends
one byte a second never trips them, so a request with a 5 s timeout could last minutes. Here every
socket operation of a request is bounded by what is left of the provider's
:func:`~vlmexplore.vlm.providers.deadline.deadline`, and one that starts after it passed raises the
transport's timeout error, which each SDK maps to its own timeout exception: connecting, sending,
the headers and every byte of the body all count against the one deadline.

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

from vlmexplore.vlm.providers.deadline import remaining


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
    """httpx's transport with every socket operation bounded by :func:`deadline`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        pool = self._pool  # httpx keeps its connection pool here; its network backend makes the sockets
        pool._network_backend = _Backend(pool._network_backend)


def _env_proxy(base_url: str) -> str | None:
    url = urllib.parse.urlsplit(base_url or "https://api.invalid")
    host = url.hostname or ""
    proxies = urllib.request.getproxies()
    if not proxies or (host and urllib.request.proxy_bypass(host)):
        return None
    return proxies.get(url.scheme or "https") or proxies.get("all")


def deadline_client(base_url: str, timeout_s: float) -> httpx2.Client:
    """An httpx client for a provider SDK (``http_client=``): per-operation timeout ``timeout_s``,
    and a total deadline per request inside ``deadline()``."""
    return httpx2.Client(transport=DeadlineTransport(proxy=_env_proxy(base_url)), timeout=timeout_s,
                         follow_redirects=True)
