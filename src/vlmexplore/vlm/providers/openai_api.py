"""OpenAI and any OpenAI-compatible server (vLLM, Ollama, LM Studio, llama.cpp) through ``openai``.

Key from ``OPENAI_API_KEY``. With ``vlm.base_url`` (e.g. ``http://localhost:8000/v1``) the key
may be absent: local servers ignore it, so a placeholder is sent. With a base URL and no model
name, the server's first listed model (``GET /models``) is used. :meth:`OpenAIProvider.check` lists
the models and checks the one asked for is among them. ``vlm.temperature`` None sends none.

A message whose content is text only is sent as one string (the chat templates that local servers
build in keep only string content); content parts are used where images go. With
``vlm.stream`` the reply is streamed (``stream_options.include_usage`` asks for the token counts),
so a request cut at its deadline closes the connection, which stops the server's generation. A
stream without usage (llama-cpp-python sends none) counts one output token a streamed piece (what
llama.cpp and vLLM send) and no input tokens. A stream cut at its deadline after the first line
of the answer came whole (the number, with the reasoning still coming) is that answer, its finish
``deadline``: a slow CPU server then costs the reasoning, not the decision.
"""

from __future__ import annotations

import base64
import time
import urllib.parse
from typing import Any, NamedTuple

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.printable import printable
from vlmexplore.vlm.chat import (
    BadReply,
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
from vlmexplore.vlm.providers.base import (
    SHAPE_ERRORS,
    SdkProvider,
    error_for_status,
    split_query,
    turn_content,
)

DEFAULT_MODEL = "gpt-4o"  # the model the paper compared against
KEY_VARS = ("OPENAI_API_KEY",)
PLACEHOLDER_KEY = "not-needed"


def _image(p: ImagePart) -> dict[str, Any]:
    return {"type": "image_url", "image_url": {"url": f"data:image/png;base64,{base64.b64encode(p.png).decode('ascii')}"}}


def _first_line_done(text: str) -> bool:
    """The first non-blank line of ``text`` is complete (a line break follows it)."""
    head, sep, _ = text.lstrip().partition("\n")
    return bool(sep and head.strip())


class _EmptyStream(BadReply):
    """A 200 stream with no event in it."""


class _Usage(NamedTuple):
    prompt_tokens: int
    completion_tokens: int


class OpenAIProvider(SdkProvider):
    name = "openai"
    sdk_module = "openai"
    KEY_VARS = KEY_VARS
    DEFAULT_MODEL = DEFAULT_MODEL
    check_request = "GET /v1/models"
    lists_models = True  # check() lists the models (a server may have no such list)

    def __init__(self, cfg: VlmConfig) -> None:
        super().__init__(cfg, key_required=not cfg.base_url)
        import openai

        self._openai = openai
        base, query = split_query(cfg.base_url)
        self._client = openai.OpenAI(api_key=self.key or PLACEHOLDER_KEY, base_url=base or None,
                                     max_retries=0, timeout=cfg.timeout_s,
                                     http_client=self.http_client, default_query=query or None)
        self._closables.insert(0, self._client)
        self.model = cfg.model or ("" if cfg.base_url else DEFAULT_MODEL)
        if cfg.base_url:
            self.check_request = f"GET {urllib.parse.urlsplit(base).path.rstrip('/')}/models"

    def list_models(self, timeout_s: float) -> list[str]:
        """The model ids the server lists (``GET /models``), made printable."""
        page, latency = self.request(lambda: self._client.with_options(timeout=timeout_s).models.list(), timeout_s)
        return self.reading(lambda: [printable(str(m.id))[:200] for m in page.data], latency)  # type: ignore[arg-type,return-value]

    def check(self, timeout_s: float) -> list[str]:
        ids = self.list_models(timeout_s)
        if not self.model:
            if not ids:
                raise ModelNotFound("the server lists no model: pass --vlm-model")
            self.model = ids[0]
        elif self.model not in ids and f"{self.model}:latest" not in ids:
            raise ModelNotFound(f"model {self.model!r} is not listed", listed=ids)
        return ids

    @staticmethod
    def _messages(history: list[Turn]) -> list[dict[str, Any]]:
        return [{"role": "assistant", "content": t.text} if t.role == "model" else
                {"role": "user", "content": turn_content(t, _image)} for t in history]

    def _kwargs(self, history: list[Turn]) -> dict[str, Any]:
        c = self.cfg
        kwargs: dict[str, Any] = {"model": self.model, "messages": self._messages(history)}
        if c.temperature is not None:
            kwargs["temperature"] = c.temperature
        if c.base_url:
            kwargs["max_tokens"] = c.max_output_tokens  # what vLLM / Ollama / llama.cpp read
        else:  # OpenAI's reasoning models spend part of it thinking
            kwargs["max_completion_tokens"] = c.max_output_tokens + c.thinking_tokens
        if c.stream:
            kwargs["stream"] = True
            kwargs["stream_options"] = {"include_usage": True}
        return kwargs

    def send(self, history: list[Turn], timeout_s: float) -> Reply:
        if not self.model:
            self.check(timeout_s)
        kwargs = self._kwargs(history)
        if self.cfg.stream:
            t0 = time.monotonic()
            try:
                return self.request(lambda: self._streamed(kwargs, timeout_s), timeout_s)[0]
            except _EmptyStream:
                # llama-cpp-python answers a request it rejects (one over the context) with an empty
                # 200 stream, then drops the connection it said it would keep: asked again unstreamed
                # on a new connection, it says why (a 400 the session can act on).
                from vlmexplore.vlm.providers.http import drop_connections

                drop_connections(self.http_client)
                timeout_s -= time.monotonic() - t0
                for key in ("stream", "stream_options"):
                    kwargs.pop(key)
        r, latency = self.request(lambda: self._client.with_options(timeout=timeout_s).chat.completions.create(
            **kwargs), timeout_s)
        return self.reading(lambda: self._whole(r, latency), latency)

    def _whole(self, r: Any, latency: float) -> Reply:
        if isinstance(r, (str, bytes)):
            raise BadReply("the reply is not JSON (the server sent text or HTML)", latency)
        usage = getattr(r, "usage", None)
        if not r.choices:
            raise EmptyReply("no choices in the reply", latency)
        ch = r.choices[0]
        msg = ch.message
        if getattr(msg, "refusal", None):
            raise Refused(f"model refused: {printable(str(msg.refusal))[:120]}", latency)
        text = msg.content or ""
        return self._reply(text, ch.finish_reason, usage, getattr(r, "model", None), latency)

    def _reply(self, text: Any, finish: Any, usage: Any, model: Any, latency: float) -> Reply:
        if not isinstance(text, str):
            raise BadReply(f"the reply's text is a {type(text).__name__}, not text", latency)
        if finish == "content_filter":
            raise Refused("reply blocked: finish_reason content_filter", latency)
        if not text.strip():
            raise EmptyReply(f"no text in the reply (finish_reason {printable(finish)[:40]})", latency)
        t_in = getattr(usage, "prompt_tokens", 0) if usage is not None else 0
        t_out = getattr(usage, "completion_tokens", 0) if usage is not None else 0
        used = printable(model)[:200] if isinstance(model, str) and model else self.model
        return Reply(text, t_in, t_out, latency, used, printable(finish)[:40])

    def _streamed(self, kwargs: dict[str, Any], timeout_s: float) -> Reply:
        """Read the stream chunk by chunk; leaving early (the deadline, a fault) closes it, and so
        the connection, which tells the server to stop generating."""
        t0 = time.monotonic()
        stream = self._client.with_options(timeout=timeout_s).chat.completions.create(**kwargs)
        if isinstance(stream, (str, bytes)) or not hasattr(stream, "close"):
            raise BadReply("the reply is not a stream of events (the server sent text or HTML)", 0.0)
        texts: list[str] = []
        finish: Any = ""
        usage: Any = None
        model: Any = None
        events = pieces = 0
        try:
            for chunk in stream:
                events += 1
                usage = getattr(chunk, "usage", None) or usage
                model = getattr(chunk, "model", None) or model
                for ch in chunk.choices or []:
                    delta = ch.delta
                    if getattr(delta, "refusal", None):
                        raise Refused(f"model refused: {printable(str(delta.refusal))[:120]}", time.monotonic() - t0)
                    piece = getattr(delta, "content", None)
                    if piece is not None:
                        if not isinstance(piece, str):
                            raise BadReply(f"a streamed piece of text is a {type(piece).__name__}",
                                           time.monotonic() - t0)
                        texts.append(piece)
                        pieces += bool(piece)
                    finish = ch.finish_reason or finish
        except ProviderError:
            raise
        except SHAPE_ERRORS as exc:
            raise BadReply(f"the stream is not an openai answer ({type(exc).__name__})", time.monotonic() - t0) from None
        except Exception as exc:
            if not ("Timeout" in type(exc).__name__ and _first_line_done("".join(texts))):
                raise
            finish = "deadline"  # the answer's first line came whole before the deadline: it is the answer
        finally:
            stream.close()
        latency = time.monotonic() - t0
        if not events:
            response = getattr(stream, "response", None)
            kind = str(getattr(response, "headers", {}).get("content-type", "")) if response is not None else ""
            cls = _EmptyStream if kind.startswith("text/event-stream") else BadReply
            raise cls("the stream held no event (the server sent text or HTML?)", latency)
        if usage is None:  # a server that reports no usage in a stream (llama-cpp-python): one token a piece
            usage = _Usage(0, pieces)
        return self._reply("".join(texts), finish, usage, model, latency)

    def _map_sdk(self, exc: BaseException, msg: str, latency: float) -> ProviderError | None:
        o = self._openai
        if isinstance(exc, o.APITimeoutError):
            return ProviderTimeout(msg, latency)
        if isinstance(exc, o.APIConnectionError):
            return NetworkError(msg, latency)
        if isinstance(exc, o.APIStatusError):
            return error_for_status(int(exc.status_code), msg, exc.response.headers.get("retry-after"), latency)
        return None
