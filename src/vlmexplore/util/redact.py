"""Secrets kept out of every output: one function, :func:`redact`, used by every writer.

``redact(value, secrets)`` returns ``value`` (text, or dicts, lists and tuples of them, to any
depth) with

- every occurrence of each secret string (an API key) replaced by ``***``;
- in every URL inside the text, the credentials replaced by ``***``: the user-info part
  (``https://user:pass@host`` becomes ``https://***@host``) and the values of query parameters
  that carry keys (``?api_key=...``, ``key``, ``token``, ``access_token``, ``password``, ``secret``,
  ``sig``...), whether or not they were listed as secrets.

:func:`env_secrets` gives the values of the API-key environment variables the VLM providers
read, so that a writer that knows nothing of providers can pass them.

Nothing here imports another part of the package.
"""

from __future__ import annotations

import base64
import os
import re
import urllib.parse
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

MASK = "***"
MIN_SECRET_LEN = 6  # shorter strings are not treated as secrets (they would mangle ordinary text)

# Every API-key variable a provider reads (each provider's KEY_VARS is a subset; a test checks).
KEY_ENV_VARS = ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY", "ANTHROPIC_API_KEY")

_USERINFO = re.compile(r"(?i)\b([a-z][a-z0-9+.\-]*://)[^\s/?#@'\"<>]+@")
_SECRET_QUERY = re.compile(
    r"(?i)([?&;](?:api[_-]?key|apikey|key|token|access[_-]?token|auth|authorization|password|passwd|pwd|"
    r"secret|client[_-]?secret|sig|signature|x-goog-api-key)=)[^&;#\s'\"<>]*")

T = TypeVar("T")


def env_secrets(names: Iterable[str] = KEY_ENV_VARS, environ: Mapping[str, str] | None = None) -> list[str]:
    """The non-empty values of the environment variables ``names``."""
    env = os.environ if environ is None else environ
    return [v.strip() for n in names if (v := env.get(n, "")) and v.strip()]


def _text(text: str, secrets: list[str]) -> str:
    for s in secrets:
        text = text.replace(s, MASK)
    if "://" in text:
        text = _USERINFO.sub(lambda m: m.group(1) + MASK + "@", text)
    if "=" in text:
        text = _SECRET_QUERY.sub(lambda m: m.group(1) + MASK, text)
    return text


def redact(value: T, secrets: Iterable[str] = ()) -> T:
    """``value`` with every secret and every URL credential replaced by ``***`` (see the module)."""
    keys = sorted({s for s in secrets if s and len(s) >= MIN_SECRET_LEN}, key=len, reverse=True)
    return _walk(value, keys)  # type: ignore[no-any-return]


def _walk(value: Any, secrets: list[str]) -> Any:
    if isinstance(value, str):
        return _text(value, secrets)
    if isinstance(value, dict):
        return {_walk(k, secrets): _walk(v, secrets) for k, v in value.items()}
    if isinstance(value, list):
        return [_walk(v, secrets) for v in value]
    if isinstance(value, tuple):
        return tuple(_walk(v, secrets) for v in value)
    return value


def url_secrets(url: str) -> list[str]:
    """The credentials inside ``url`` as literal strings (user-info, its Basic-auth encoding,
    key-carrying query values), for scrubbing text where they may appear outside the URL."""
    out: list[str] = []
    for m in re.finditer(r"(?i)\b[a-z][a-z0-9+.\-]*://([^\s/?#@'\"<>]+)@", url):
        userinfo = urllib.parse.unquote(m.group(1))
        out.extend(p for p in userinfo.split(":") if p)
        out.append(base64.b64encode(userinfo.encode()).decode())  # as sent in "Authorization: Basic ..."
    for m in _SECRET_QUERY.finditer(url):
        value = url[m.end(1):m.end()]
        if value:
            out.append(value)
    return [s for s in out if len(s) >= MIN_SECRET_LEN]
