"""Anthropic Claude through ``anthropic``. Key from ``ANTHROPIC_API_KEY``.

``vlm.temperature`` is not sent: the Messages API of this SDK (2.x) has no temperature parameter.
:meth:`AnthropicProvider.check` looks the model up (``GET /v1/models/{model}``).
"""

from __future__ import annotations

import base64
from typing import Any

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.printable import printable
from vlmexplore.vlm.chat import (
    EmptyReply,
    ImagePart,
    ModelNotFound,
    NetworkError,
    ProviderError,
    ProviderTimeout,
    Refused,
    Reply,
    Turn,
)
from vlmexplore.vlm.providers.base import SdkProvider, error_for_status, split_query, turn_content

DEFAULT_MODEL = "claude-sonnet-4-5"
KEY_VARS = ("ANTHROPIC_API_KEY",)


def _image(p: ImagePart) -> dict[str, Any]:
    return {"type": "image", "source": {"type": "base64", "media_type": "image/png",
                                        "data": base64.b64encode(p.png).decode("ascii")}}


class AnthropicProvider(SdkProvider):
    name = "anthropic"
    sdk_module = "anthropic"
    KEY_VARS = KEY_VARS
    DEFAULT_MODEL = DEFAULT_MODEL
    check_request = "GET /v1/models/{model}"

    def __init__(self, cfg: VlmConfig) -> None:
        super().__init__(cfg)
        import anthropic

        self._anthropic = anthropic
        base, query = split_query(cfg.base_url)
        self._client = anthropic.Anthropic(api_key=self.key, base_url=base or None, max_retries=0,
                                           timeout=cfg.timeout_s,
                                           http_client=self.http_client, default_query=query or None)
        self._closables.insert(0, self._client)

    def check(self, timeout_s: float) -> list[str]:
        try:
            info, _ = self.request(
                lambda: self._client.with_options(timeout=timeout_s).models.retrieve(self.model), timeout_s)
        except ProviderError as err:
            if err.status == 404:
                raise ModelNotFound(f"model {self.model!r} not found: {err}") from None
            raise
        return [printable(str(getattr(info, "id", self.model)))[:200]]

    @staticmethod
    def _messages(history: list[Turn]) -> list[dict[str, Any]]:
        return [{"role": "assistant", "content": t.text} if t.role == "model" else
                {"role": "user", "content": turn_content(t, _image)} for t in history]

    def send(self, history: list[Turn], timeout_s: float) -> Reply:
        r, latency = self.request(lambda: self._client.with_options(timeout=timeout_s).messages.create(
            model=self.model, max_tokens=self.cfg.max_output_tokens,
            messages=self._messages(history)), timeout_s)  # type: ignore[arg-type]
        return self.reading(lambda: self._read(r, latency), latency)

    def _read(self, r: Any, latency: float) -> Reply:
        usage = getattr(r, "usage", None)
        t_in = getattr(usage, "input_tokens", 0) if usage else 0
        t_out = getattr(usage, "output_tokens", 0) if usage else 0
        stop = printable(str(r.stop_reason))[:40]
        if r.stop_reason == "refusal":
            raise Refused("model refused: stop_reason refusal", latency)
        text = "".join(b.text for b in r.content if getattr(b, "type", "") == "text")
        if not text.strip():
            raise EmptyReply(f"no text in the reply (stop_reason {stop})", latency)
        model = getattr(r, "model", None)
        return Reply(text, t_in, t_out, latency, printable(model)[:200] if isinstance(model, str) and model
                     else self.model, stop)

    def _map_sdk(self, exc: BaseException, msg: str, latency: float) -> ProviderError | None:
        a = self._anthropic
        if isinstance(exc, a.APITimeoutError):
            return ProviderTimeout(msg, latency)
        if isinstance(exc, a.APIConnectionError):
            return NetworkError(msg, latency)
        if isinstance(exc, a.APIStatusError):
            return error_for_status(int(exc.status_code), msg, exc.response.headers.get("retry-after"), latency)
        return None
