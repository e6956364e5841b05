"""OpenAI and any OpenAI-compatible server (vLLM, Ollama, LM Studio, llama.cpp) through ``openai``.

Key from ``OPENAI_API_KEY``. With ``vlm.base_url`` (e.g. ``http://localhost:8000/v1``) the key
may be absent: local servers ignore it, so a placeholder is sent. With a base URL and no model
name, the server's first listed model (``GET /models``) is used. :meth:`OpenAIProvider.check` lists
the models and checks the one asked for is among them. ``vlm.temperature`` None sends none.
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

DEFAULT_MODEL = "gpt-4o"  # the model the paper compared against
KEY_VARS = ("OPENAI_API_KEY",)
PLACEHOLDER_KEY = "not-needed"


class OpenAIProvider:
    name = "openai"
    simulated = False

    def __init__(self, cfg: VlmConfig) -> None:
        require_sdk("openai", "openai")
        import openai

        from vlmexplore.vlm.providers.http import deadline_client

        self._openai = openai
        self._cfg = cfg
        self._key = key_from_env(KEY_VARS, "openai", required=not cfg.base_url)
        self._http_client = deadline_client(cfg.base_url, cfg.timeout_s)
        base, query = split_query(cfg.base_url)
        self._client = openai.OpenAI(api_key=self._key or PLACEHOLDER_KEY, base_url=base or None,
                                     max_retries=0, timeout=cfg.timeout_s,
                                     http_client=self._http_client, default_query=query or None)
        self.model = cfg.model or ("" if cfg.base_url else DEFAULT_MODEL)
        self.key_vars = KEY_VARS
        self.has_key = bool(self._key)

    def secrets(self) -> list[str]:
        return ([self._key] if self._key else []) + url_secrets(self._cfg.base_url)

    def check(self, timeout_s: float) -> list[str]:
        t0 = time.monotonic()
        try:
            with deadline(timeout_s):
                ids = [m.id for m in self._client.with_options(timeout=timeout_s).models.list().data]
        except Exception as exc:  # noqa: BLE001 - mapped to typed errors below
            err = self._map(exc, time.monotonic() - t0)
            if err.status in (404, 405) and self._cfg.base_url and self.model:
                return []  # a server without a model list (some proxies): nothing more to check here
            raise err from None
        if not self.model:
            if not ids:
                raise ModelNotFound("the server lists no model: pass --vlm-model")
            self.model = ids[0]
        elif self.model not in ids and f"{self.model}:latest" not in ids:
            raise ModelNotFound(f"model {self.model!r} is not listed", listed=ids)
        return ids

    @staticmethod
    def _messages(history: list[Turn]) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        for turn in history:
            if turn.role == "model":
                out.append({"role": "assistant", "content": turn.text})
                continue
            content: list[dict[str, Any]] = []
            for p in turn.parts:
                if isinstance(p, TextPart):
                    content.append({"type": "text", "text": p.text})
                elif isinstance(p, ImagePart):
                    b64 = base64.b64encode(p.png).decode("ascii")
                    content.append({"type": "image_url", "image_url": {"url": f"data:image/png;base64,{b64}"}})
            out.append({"role": "user", "content": content})
        return out

    def send(self, history: list[Turn], timeout_s: float) -> Reply:
        if not self.model:
            self.check(timeout_s)
        kwargs: dict[str, Any] = {"model": self.model, "messages": self._messages(history)}
        if self._cfg.temperature is not None:
            kwargs["temperature"] = self._cfg.temperature
        if self._cfg.base_url:
            kwargs["max_tokens"] = self._cfg.max_output_tokens  # what vLLM / Ollama read
        else:
            kwargs["max_completion_tokens"] = self._cfg.max_output_tokens
        t0 = time.monotonic()
        try:
            with deadline(timeout_s):
                r = self._client.with_options(timeout=timeout_s).chat.completions.create(**kwargs)
        except Exception as exc:  # noqa: BLE001 - mapped to typed errors below
            raise self._map(exc, time.monotonic() - t0) from None
        latency = time.monotonic() - t0
        usage = getattr(r, "usage", None)
        t_in = int(getattr(usage, "prompt_tokens", 0) or 0) if usage else 0
        t_out = int(getattr(usage, "completion_tokens", 0) or 0) if usage else 0
        if not r.choices:
            raise EmptyReply("no choices in the reply", latency)
        ch = r.choices[0]
        msg = ch.message
        if getattr(msg, "refusal", None):
            raise Refused(f"model refused: {str(msg.refusal)[:120]}", latency)
        if ch.finish_reason == "content_filter":
            raise Refused("reply blocked: finish_reason content_filter", latency)
        text = msg.content or ""
        if not text.strip():
            raise EmptyReply(f"no text in the reply (finish_reason {ch.finish_reason})", latency)
        return Reply(text, t_in, t_out, latency, getattr(r, "model", None) or self.model, str(ch.finish_reason))

    def _map(self, exc: BaseException, latency: float) -> ProviderError:
        o = self._openai
        msg = elapsed_error_message(exc, self.secrets())
        if isinstance(exc, o.APITimeoutError):
            return ProviderTimeout(msg, latency)
        if isinstance(exc, o.APIConnectionError):
            return NetworkError(msg, latency)
        if isinstance(exc, o.APIStatusError):
            return error_for_status(int(exc.status_code), msg, exc.response.headers.get("retry-after"), latency)
        return ProviderError(msg, latency)

    def close(self) -> None:
        for c in (self._client, self._http_client):  # the SDK may leave a client it was given open
            try:
                c.close()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
