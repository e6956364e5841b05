"""Google Gemini through google-genai (the paper's model: gemini-2.5-pro).

Key from ``GEMINI_API_KEY`` or ``GOOGLE_API_KEY``. ``vlm.base_url`` points the SDK elsewhere (a
proxy, or a test server). The SDK's own retries are off; the session retries. ``vlm.temperature``
None sends none (the paper's code). :meth:`GeminiProvider.check` looks the model up
(``models.get``).
"""

from __future__ import annotations

from typing import Any

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.printable import printable
from vlmexplore.vlm.chat import (
    EmptyReply,
    ImagePart,
    ModelNotFound,
    ProviderError,
    Refused,
    Reply,
    TextPart,
    Turn,
    token_count,
)
from vlmexplore.vlm.providers.base import SdkProvider, error_for_status

DEFAULT_MODEL = "gemini-2.5-pro"
KEY_VARS = ("GEMINI_API_KEY", "GOOGLE_API_KEY")
_BLOCKED = {"SAFETY", "PROHIBITED_CONTENT", "BLOCKLIST", "SPII", "RECITATION", "IMAGE_SAFETY",
            "IMAGE_PROHIBITED_CONTENT", "LANGUAGE"}


class GeminiProvider(SdkProvider):
    name = "gemini"
    sdk_module = "google.genai"
    KEY_VARS = KEY_VARS
    DEFAULT_MODEL = DEFAULT_MODEL
    check_request = "models.get (GET /{version}/models/{model})"

    def __init__(self, cfg: VlmConfig) -> None:
        super().__init__(cfg)
        from google import genai
        from google.genai import types

        self._types = types
        opts: dict[str, Any] = {"timeout": int(max(1.0, cfg.timeout_s * 1000)),
                                "retry_options": types.HttpRetryOptions(attempts=1),
                                "httpx_client": self.http_client}
        if cfg.base_url:
            opts["base_url"] = cfg.base_url
        self._client = genai.Client(api_key=self.key, http_options=types.HttpOptions(**opts))
        self._closables.insert(0, self._client)

    def _http(self, timeout_s: float) -> Any:
        t = self._types
        return t.HttpOptions(timeout=int(max(1.0, timeout_s * 1000)), retry_options=t.HttpRetryOptions(attempts=1))

    def check(self, timeout_s: float) -> list[str]:
        try:
            info, _ = self.request(lambda: self._client.models.get(
                model=self.model, config={"http_options": self._http(timeout_s)}), timeout_s)
        except ProviderError as err:
            if err.status == 404:
                raise ModelNotFound(f"model {self.model!r} not found: {err}") from None
            raise
        return [printable(str(getattr(info, "name", "") or self.model))[:200]]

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
            temperature=self.cfg.temperature,  # None: not sent
            max_output_tokens=self.cfg.max_output_tokens + self.cfg.thinking_tokens,  # 2.5 models think inside it
            http_options=self._http(timeout_s),
        )
        r, latency = self.request(lambda: self._client.models.generate_content(
            model=self.model, contents=self._contents(history), config=config), timeout_s)
        return self.reading(lambda: self._read(r, latency), latency)

    def _read(self, r: Any, latency: float) -> Reply:
        usage = r.usage_metadata
        t_in = getattr(usage, "prompt_token_count", 0) if usage else 0
        t_out = 0
        if usage:  # thinking counts as output
            t_out = token_count(getattr(usage, "candidates_token_count", 0)) + token_count(
                getattr(usage, "thoughts_token_count", 0))
        fb = getattr(r, "prompt_feedback", None)
        if fb is not None and getattr(fb, "block_reason", None):
            raise Refused(f"prompt blocked: {printable(fb.block_reason)[:60]}", latency)
        if not r.candidates:
            raise EmptyReply("no candidates in the reply", latency)
        cand = r.candidates[0]
        finish = printable(getattr(cand.finish_reason, "value", cand.finish_reason) or "")[:40]
        if finish in _BLOCKED:
            raise Refused(f"reply blocked: finishReason {finish}", latency)
        texts = []
        if cand.content and cand.content.parts:
            texts = [p.text for p in cand.content.parts if p.text and not getattr(p, "thought", False)]
        text = "".join(texts)
        if not text.strip():
            raise EmptyReply(f"no text in the reply (finishReason {finish or 'none'})", latency)
        model = getattr(r, "model_version", None)
        return Reply(text, t_in, t_out, latency, printable(model)[:200] if isinstance(model, str) and model
                     else self.model, finish)

    def _map_sdk(self, exc: BaseException, msg: str, latency: float) -> ProviderError | None:
        from google.genai import errors as ge

        if isinstance(exc, ge.APIError):
            resp = getattr(exc, "response", None)
            headers = getattr(resp, "headers", None) if resp is not None else None
            retry_after = headers.get("retry-after") if headers is not None else None
            return error_for_status(int(getattr(exc, "code", 0) or 0), msg, retry_after, latency)
        return None
