"""Anthropic Claude through ``anthropic``. Key from ``ANTHROPIC_API_KEY``.

``vlm.temperature`` is not sent: the Messages API of this SDK (2.x) has no temperature parameter.
"""

from __future__ import annotations

import base64
import time
from typing import Any

from vlmexplore.core.config import VlmConfig
from vlmexplore.vlm.chat import (
    EmptyReply,
    ImagePart,
    NetworkError,
    ProviderError,
    ProviderTimeout,
    Refused,
    Reply,
    TextPart,
    Turn,
)
from vlmexplore.vlm.providers.base import elapsed_error_message, error_for_status, key_from_env, require_sdk

DEFAULT_MODEL = "claude-sonnet-4-5"
KEY_VARS = ("ANTHROPIC_API_KEY",)


class AnthropicProvider:
    name = "anthropic"
    simulated = False

    def __init__(self, cfg: VlmConfig) -> None:
        require_sdk("anthropic", "anthropic")
        import anthropic

        self._anthropic = anthropic
        self._cfg = cfg
        self._key = key_from_env(KEY_VARS, "anthropic")
        self._client = anthropic.Anthropic(api_key=self._key, base_url=cfg.base_url or None, max_retries=0,
                                           timeout=cfg.timeout_s)
        self.model = cfg.model or DEFAULT_MODEL

    def secrets(self) -> list[str]:
        return [self._key]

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
        try:
            self._client.close()
        except Exception:  # noqa: BLE001
            pass
