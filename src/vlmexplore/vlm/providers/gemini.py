"""Google Gemini through google-genai (the paper's model: gemini-2.5-pro).

Key from ``GEMINI_API_KEY`` or ``GOOGLE_API_KEY``. ``vlm.base_url`` points the SDK elsewhere (a
proxy, or a test server). The SDK's own retries are off; the session retries. ``vlm.temperature``
None sends none (the paper's code). :meth:`GeminiProvider.check` looks the model up
(``models.get``).
"""

from __future__ import annotations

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
from vlmexplore.vlm.providers.base import elapsed_error_message, error_for_status, key_from_env, require_sdk
from vlmexplore.vlm.providers.deadline import deadline

DEFAULT_MODEL = "gemini-2.5-pro"
KEY_VARS = ("GEMINI_API_KEY", "GOOGLE_API_KEY")
_BLOCKED = {"SAFETY", "PROHIBITED_CONTENT", "BLOCKLIST", "SPII", "RECITATION", "IMAGE_SAFETY",
            "IMAGE_PROHIBITED_CONTENT", "LANGUAGE"}


class GeminiProvider:
    name = "gemini"
    simulated = False

    def __init__(self, cfg: VlmConfig) -> None:
        require_sdk("google.genai", "gemini")
        self._key = key_from_env(KEY_VARS, "gemini")
        from google import genai
        from google.genai import types

        from vlmexplore.vlm.providers.http import deadline_client

        self._types = types
        self.model = cfg.model or DEFAULT_MODEL
        self._cfg = cfg
        opts: dict[str, Any] = {"timeout": int(max(1.0, cfg.timeout_s * 1000)),
                                "retry_options": types.HttpRetryOptions(attempts=1)}
        if cfg.base_url:
            opts["base_url"] = cfg.base_url
        self._http_client = deadline_client(cfg.base_url, cfg.timeout_s)
        opts["httpx_client"] = self._http_client
        self._timeout_s = cfg.timeout_s
        self._client = genai.Client(api_key=self._key, http_options=types.HttpOptions(**opts))
        self.key_vars = KEY_VARS
        self.has_key = True

    def secrets(self) -> list[str]:
        return [self._key] + url_secrets(self._cfg.base_url)

    def _http(self, timeout_s: float) -> Any:
        t = self._types
        return t.HttpOptions(timeout=int(max(1.0, timeout_s * 1000)), retry_options=t.HttpRetryOptions(attempts=1))

    def check(self, timeout_s: float) -> list[str]:
        t0 = time.monotonic()
        try:
            with deadline(timeout_s):
                info = self._client.models.get(model=self.model, config={"http_options": self._http(timeout_s)})
        except Exception as exc:  # noqa: BLE001 - mapped to typed errors below
            err = self._map(exc, time.monotonic() - t0)
            if err.status == 404:
                raise ModelNotFound(f"model {self.model!r} not found: {err}") from None
            raise err from None
        return [str(getattr(info, "name", "") or self.model)]

    def _contents(self, history: list[Turn]) -> list[Any]:
        t = self._types
        out = []
        for turn in history:
            parts = []
            for p in turn.parts:
                if isinstance(p, TextPart):
                    parts.append(t.Part.from_text(text=p.text))
                elif isinstance(p, ImagePart):
                    parts.append(t.Part.from_bytes(data=p.png, mime_type="image/png"))
            out.append(t.Content(role="model" if turn.role == "model" else "user", parts=parts))
        return out

    def send(self, history: list[Turn], timeout_s: float) -> Reply:
        t = self._types
        config = t.GenerateContentConfig(
            temperature=self._cfg.temperature,  # None: not sent
            max_output_tokens=self._cfg.max_output_tokens,
            http_options=self._http(timeout_s),
        )
        t0 = time.monotonic()
        try:
            with deadline(timeout_s):
                r = self._client.models.generate_content(model=self.model, contents=self._contents(history),
                                                         config=config)
        except Exception as exc:  # noqa: BLE001 - mapped to typed errors below
            raise self._map(exc, time.monotonic() - t0) from None
        latency = time.monotonic() - t0
        usage = r.usage_metadata
        t_in = int(getattr(usage, "prompt_token_count", 0) or 0) if usage else 0
        t_out = 0
        if usage:
            t_out = int(getattr(usage, "candidates_token_count", 0) or 0) + int(
                getattr(usage, "thoughts_token_count", 0) or 0)
        fb = getattr(r, "prompt_feedback", None)
        if fb is not None and getattr(fb, "block_reason", None):
            raise Refused(f"prompt blocked: {fb.block_reason}", latency)
        if not r.candidates:
            raise EmptyReply("no candidates in the reply", latency)
        cand = r.candidates[0]
        finish = str(getattr(cand.finish_reason, "value", cand.finish_reason) or "")
        if finish in _BLOCKED:
            raise Refused(f"reply blocked: finishReason {finish}", latency)
        texts = []
        if cand.content and cand.content.parts:
            texts = [p.text for p in cand.content.parts if p.text and not getattr(p, "thought", False)]
        text = "".join(texts)
        if not text.strip():
            raise EmptyReply(f"no text in the reply (finishReason {finish or 'none'})", latency)
        return Reply(text, t_in, t_out, latency, getattr(r, "model_version", None) or self.model, finish)

    def _map(self, exc: BaseException, latency: float) -> ProviderError:
        from google.genai import errors as ge

        msg = elapsed_error_message(exc, self.secrets())
        if isinstance(exc, ge.APIError):
            resp = getattr(exc, "response", None)
            headers = getattr(resp, "headers", None) if resp is not None else None
            retry_after = headers.get("retry-after") if headers is not None else None
            return error_for_status(int(getattr(exc, "code", 0) or 0), msg, retry_after, latency)
        name = exc.__class__.__name__
        if "Timeout" in name:
            return ProviderTimeout(msg, latency)
        if any(k in name for k in ("Connect", "Network", "Transport", "Protocol", "RemoteProtocol", "Read")):
            return NetworkError(msg, latency)
        if isinstance(exc, OSError):
            return NetworkError(msg, latency)
        return ProviderError(msg, latency)

    def close(self) -> None:
        for c in (self._client, self._http_client):  # the SDK leaves a client it was given open
            try:
                c.close()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
