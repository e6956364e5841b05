"""Anthropic Claude through ``anthropic``. Key from ``ANTHROPIC_API_KEY``.

``vlm.temperature`` is not sent: the Messages API of this SDK (2.x) has no temperature parameter.
:meth:`AnthropicProvider.check` looks the model up (``GET /v1/models/{model}``).
"""

from __future__ import annotations

import base64
import time
from typing import Any

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.redact import url_secrets
from vlmexplore.vlm.chat import (
    EmptyReply,
    ImagePart,
    ModelNotFound,
    NetworkError,
    ProviderError,
    ProviderTimeout,
    Refused,
    Reply,
    TextPart,
    Turn,
)
from vlmexplore.vlm.providers.base import (
    elapsed_error_message,
    error_for_status,
    key_from_env,
    require_sdk,
    split_query,
)
from vlmexplore.vlm.providers.deadline import deadline

DEFAULT_MODEL = "claude-sonnet-4-5"
KEY_VARS = ("ANTHROPIC_API_KEY",)


class AnthropicProvider:
    name = "anthropic"
    simulated = False

    def __init__(self, cfg: VlmConfig) -> None:
        require_sdk("anthropic", "anthropic")
        import anthropic

        from vlmexplore.vlm.providers.http import deadline_client

        self._anthropic = anthropic
        self._cfg = cfg
        self._key = key_from_env(KEY_VARS, "anthropic")
        self._http_client = deadline_client(cfg.base_url, cfg.timeout_s)
        base, query = split_query(cfg.base_url)
        self._client = anthropic.Anthropic(api_key=self._key, base_url=base or None, max_retries=0,
                                           timeout=cfg.timeout_s,
                                           http_client=self._http_client, default_query=query or None)
        self.model = cfg.model or DEFAULT_MODEL
        self.key_vars = KEY_VARS
        self.has_key = True

    def secrets(self) -> list[str]:
        return [self._key] + url_secrets(self._cfg.base_url)

    def check(self, timeout_s: float) -> list[str]:
        t0 = time.monotonic()
        try:
            with deadline(timeout_s):
                info = self._client.with_options(timeout=timeout_s).models.retrieve(self.model)
        except Exception as exc:  # noqa: BLE001 - mapped to typed errors below
            err = self._map(exc, time.monotonic() - t0)
            if err.status == 404:
                raise ModelNotFound(f"model {self.model!r} not found: {err}") from None
            raise err from None
        return [str(getattr(info, "id", self.model))]

    @staticmethod
    def _messages(history: list[Turn]) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        for turn in history:
            if turn.role == "model":
                out.append({"role": "assistant", "content": [{"type": "text", "text": turn.text}]})
                continue
            content: list[dict[str, Any]] = []
            for p in turn.parts:
                if isinstance(p, TextPart):
                    content.append({"type": "text", "text": p.text})
                elif isinstance(p, ImagePart):
                    content.append({"type": "image", "source": {
                        "type": "base64", "media_type": "image/png",
                        "data": base64.b64encode(p.png).decode("ascii")}})
            out.append({"role": "user", "content": content})
        return out

    def send(self, history: list[Turn], timeout_s: float) -> Reply:
        t0 = time.monotonic()
        try:
            with deadline(timeout_s):
                r = self._client.with_options(timeout=timeout_s).messages.create(
                    model=self.model, max_tokens=self._cfg.max_output_tokens,
                    messages=self._messages(history))  # type: ignore[arg-type]
        except Exception as exc:  # noqa: BLE001 - mapped to typed errors below
            raise self._map(exc, time.monotonic() - t0) from None
        latency = time.monotonic() - t0
        usage = getattr(r, "usage", None)
        t_in = int(getattr(usage, "input_tokens", 0) or 0) if usage else 0
        t_out = int(getattr(usage, "output_tokens", 0) or 0) if usage else 0
        if r.stop_reason == "refusal":
            raise Refused("model refused: stop_reason refusal", latency)
        text = "".join(getattr(b, "text", "") for b in r.content if getattr(b, "type", "") == "text")
        if not text.strip():
            raise EmptyReply(f"no text in the reply (stop_reason {r.stop_reason})", latency)
        return Reply(text, t_in, t_out, latency, getattr(r, "model", None) or self.model, str(r.stop_reason))

    def _map(self, exc: BaseException, latency: float) -> ProviderError:
        a = self._anthropic
        msg = elapsed_error_message(exc, self.secrets())
        if isinstance(exc, a.APITimeoutError):
            return ProviderTimeout(msg, latency)
        if isinstance(exc, a.APIConnectionError):
            return NetworkError(msg, latency)
        if isinstance(exc, a.APIStatusError):
            return error_for_status(int(exc.status_code), msg, exc.response.headers.get("retry-after"), latency)
        return ProviderError(msg, latency)

    def close(self) -> None:
        for c in (self._client, self._http_client):  # the SDK may leave a client it was given open
            try:
                c.close()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
