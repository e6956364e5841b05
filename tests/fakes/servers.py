"""Fake VLM provider servers on 127.0.0.1 speaking each vendor's HTTP protocol.

One :class:`FakeVlmServer` answers Gemini (``...:generateContent``, ``GET .../models/{m}``),
OpenAI-compatible (``.../chat/completions``, ``GET .../models``) and Anthropic (``.../messages``,
``GET /v1/models/{m}``) requests, each in its own reply format, so the real SDKs can be pointed at
it. Replies to POSTs are scripted per request: a list of :class:`Act` consumed in order (then
``default``), or a callable ``f(request) -> Act``; model lookups (GETs) answer from ``served``
(None: any model name is served; the list holds ``model_id``), or ``models_act`` when set (e.g.
``status(401)``). Every request is recorded (method, path, headers, JSON body). The vision check
a run makes first is answered as a vision model would (or, with ``reads_images=False``, as a
text-only one), recorded in ``vision_checks`` and not in ``requests``, so that scripts and counts
are those of the episode.

Hostile acts: ``trickle`` sends its whole response (status line, headers, body) one byte every
``delay_s``; ``echo_headers`` answers ``0`` and then the request's headers, keys included;
``html`` a 200 with an HTML page; ``wrong_types`` a 200 whose JSON has the protocol's fields with
the wrong types; ``huge`` a 200 whose reply text is ``size`` bytes; ``endless`` a chunked 200 that
never ends (until the client leaves, or ``size`` bytes); ``redirect`` a ``status`` (301/307...) to
``location``; ``gzip`` a good reply, compressed although it was asked uncompressed; ``empty_stream`` a 200
event stream with nothing in it (how llama-cpp-python rejects a streamed request over the context); ``tokens`` a good reply whose usage counts are ``usage``.

An OpenAI request with ``"stream": true`` is answered as the OpenAI API streams: server-sent
events, one ``chat.completion.chunk`` per word, then the usage chunk when
``stream_options.include_usage`` asks for it, then ``data: [DONE]``.

The wire protocols answered are those of the provider registry
(:data:`vlmexplore.vlm.providers.PROVIDERS`): :data:`WIRE_PROTOCOLS` lists them, and a protocol
there that this server cannot speak fails at import.
"""

from __future__ import annotations

import base64
import gzip
import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from vlmexplore.vlm.providers import PROVIDERS

WIRE_PROTOCOLS = tuple(e.protocol for e in PROVIDERS.values() if e.protocol)
_SPOKEN = ("gemini", "openai", "anthropic")
assert set(WIRE_PROTOCOLS) <= set(_SPOKEN), f"the fake server cannot speak {set(WIRE_PROTOCOLS) - set(_SPOKEN)}"


@dataclass
class Act:
    """What the server does with one request."""

    kind: str = "text"  # text | empty | refuse | status | slow | trickle | echo_headers | html | wrong_types
    #                      | huge | endless | tokens
    text: str = "0\nIt is the nearest."
    status: int = 200
    retry_after: str | None = None
    delay_s: float = 0.0
    message: str = ""  # error message in the error body (e.g. one that echoes the key)
    location: str = ""  # where a redirect points
    size: int = 0  # bytes of a huge or endless reply
    usage: tuple[Any, Any] = (0, 0)  # the token counts a "tokens" reply reports


def text(t: str) -> Act:
    return Act("text", text=t)


def status(code: int, retry_after: str | None = None, message: str = "") -> Act:
    return Act("status", status=code, retry_after=retry_after, message=message)


def slow(seconds: float, t: str = "0") -> Act:
    return Act("slow", text=t, delay_s=seconds)


def trickle(every_s: float = 0.2, t: str = "0") -> Act:
    """The response, status line first, one byte every ``every_s`` seconds."""
    return Act("trickle", text=t, delay_s=every_s)


def redirect(location: str, code: int = 307) -> Act:
    return Act("status", status=code, location=location)


def drip(every_s: float, t: str) -> Act:
    """A streamed answer (OpenAI ``stream: true``) whose headers come at once and then one event
    every ``every_s`` seconds, as a slow model generates."""
    return Act("drip", text=t, delay_s=every_s)


def huge(size: int) -> Act:
    return Act("huge", size=size)


def endless(limit: int = 50_000_000) -> Act:
    """A chunked reply that goes on until the client leaves (or ``limit`` bytes, so a test cannot hang)."""
    return Act("endless", size=limit)


def tokens(t_in: Any, t_out: Any, t: str = "0") -> Act:
    return Act("tokens", text=t, usage=(t_in, t_out))


EMPTY = Act("empty")
REFUSE = Act("refuse")
ECHO_HEADERS = Act("echo_headers")
HTML = Act("html")
GZIP = Act("gzip")
EMPTY_STREAM = Act("empty_stream")
WRONG_TYPES = Act("wrong_types")


@dataclass
class Request:
    method: str
    path: str
    headers: dict[str, str]
    body: dict[str, Any]
    raw: bytes = b""

    @property
    def protocol(self) -> str:
        path = self.path.split("?", 1)[0]
        if path.endswith(":generateContent"):
            return "gemini"
        if path.endswith("/chat/completions"):
            return "openai"
        if path.endswith("/messages"):
            return "anthropic"
        return "other"

    @property
    def stream(self) -> bool:
        return self.protocol == "openai" and bool(self.body.get("stream"))

    def messages(self) -> list[dict[str, Any]]:
        """The chat turns, normalised: [{role: user|model, parts: [("text", str) | ("image", bytes)]}]
        (OpenAI and Anthropic add ``raw``: the content as sent, a string or a list of parts)."""
        out: list[dict[str, Any]] = []
        if self.protocol == "gemini":
            for c in self.body.get("contents", []):
                parts: list[tuple[str, Any]] = []
                for p in c.get("parts", []):
                    if "text" in p:
                        parts.append(("text", p["text"]))
                    elif "inlineData" in p or "inline_data" in p:
                        d = p.get("inlineData") or p.get("inline_data")
                        parts.append(("image", base64.urlsafe_b64decode(d["data"])))
                out.append({"role": "model" if c.get("role") == "model" else "user", "parts": parts})
        elif self.protocol == "openai":
            for m in self.body.get("messages", []):
                parts = []
                content = m.get("content")
                if isinstance(content, str):
                    parts.append(("text", content))
                else:
                    for p in content or []:
                        if p.get("type") == "text":
                            parts.append(("text", p["text"]))
                        elif p.get("type") == "image_url":
                            url = p["image_url"]["url"]
                            parts.append(("image", base64.b64decode(url.split(",", 1)[1])))
                out.append({"role": "model" if m.get("role") == "assistant" else "user", "parts": parts,
                            "raw": content})
        elif self.protocol == "anthropic":
            for m in self.body.get("messages", []):
                parts = []
                content = m.get("content")
                if isinstance(content, str):
                    parts.append(("text", content))
                else:
                    for p in content or []:
                        if p.get("type") == "text":
                            parts.append(("text", p["text"]))
                        elif p.get("type") == "image":
                            parts.append(("image", base64.b64decode(p["source"]["data"])))
                out.append({"role": "model" if m.get("role") == "assistant" else "user", "parts": parts,
                            "raw": content})
        return out

    def n_images_last_turn(self) -> int:
        msgs = self.messages()
        return sum(1 for k, _ in msgs[-1]["parts"] if k == "image") if msgs else 0


def _tokens(req: Request) -> int:
    n = 0
    for m in req.messages():
        for k, v in m["parts"]:
            n += 258 if k == "image" else max(1, len(v) // 4)
    return n


@dataclass
class FakeVlmServer:
    script: list[Act] | Callable[[Request], Act] = field(default_factory=list)
    default: Act = field(default_factory=Act)
    requests: list[Request] = field(default_factory=list)
    model_id: str = "fake-vl-model"
    served: tuple[str, ...] | None = None  # model names served (None: any; the list shows model_id)
    models_act: Act | None = None  # how model lookups (GET) are answered instead, e.g. status(401)
    host: str = "127.0.0.1"  # another loopback address (127.0.0.2) makes a second host
    endless_sent: list[int] = field(default_factory=list)  # bytes each endless reply sent before the client left
    trickled: list[tuple[int, int]] = field(default_factory=list)  # (bytes sent, bytes in all) of each trickle
    reads_images: bool = True  # the vision check's question is answered right (False: as a text-only model)
    vision_checks: list[Request] = field(default_factory=list)  # those questions (kept out of requests)

    def __post_init__(self) -> None:
        self._lock = threading.Lock()
        self._i = 0
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - silence stderr
                pass

            def _reply(self, code: int, payload: Any, headers: dict[str, str] | None = None) -> None:
                data = json.dumps(payload).encode()
                try:
                    self.send_response(code)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    for k, v in (headers or {}).items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up (timeout test)
                    pass

            def do_GET(self) -> None:  # noqa: N802
                headers = {k.lower(): v for k, v in self.headers.items()}
                req = Request("GET", self.path, headers, {})
                with server._lock:
                    server.requests.append(req)
                proto = ("gemini" if "x-goog-api-key" in headers else
                         "anthropic" if "anthropic-version" in headers else "openai")
                path = self.path.split("?", 1)[0].rstrip("/")
                act = server.models_act
                if act is not None and act.kind == "status":
                    headers = {"Location": act.location} if act.location else {}
                    self._reply(act.status, _error_body(proto, act.status, act.message), headers)
                elif path.endswith("/models"):
                    names = list(server.served) if server.served is not None else [server.model_id]
                    self._reply(200, {"object": "list", "data": [
                        {"id": m, "object": "model", "created": 0, "owned_by": "fake"} for m in names]})
                elif "/models/" in path:
                    name = path.rsplit("/models/", 1)[1]
                    if server.served is not None and name not in server.served:
                        self._reply(404, _error_body(proto, 404, f"model {name} not found"))
                    elif proto == "gemini":
                        self._reply(200, {"name": f"models/{name}", "displayName": name,
                                          "supportedGenerationMethods": ["generateContent"]})
                    else:
                        self._reply(200, {"id": name, "type": "model", "display_name": name,
                                          "created_at": "2026-01-01T00:00:00Z"})
                else:
                    self._reply(404, _error_body(proto, 404, "not found"))

            def _trickle(self, data: bytes, every_s: float, content_type: str) -> None:
                raw = (f"HTTP/1.1 200 OK\r\nContent-Type: {content_type}\r\nContent-Length: {len(data)}\r\n\r\n"
                       .encode() + data)
                self.close_connection = True
                i = 0
                try:
                    for i in range(len(raw)):
                        self.wfile.write(raw[i:i + 1])
                        self.wfile.flush()
                        time.sleep(every_s)
                    i = len(raw)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up, as it must
                    pass
                with server._lock:
                    server.trickled.append((i, len(raw)))

            def do_POST(self) -> None:  # noqa: N802
                n = int(self.headers.get("Content-Length") or 0)
                raw = self.rfile.read(n)
                try:
                    body = json.loads(raw or b"{}")
                except json.JSONDecodeError:
                    body = {}
                req = Request("POST", self.path, {k.lower(): v for k, v in self.headers.items()}, body, raw)
                seen = _vision_answer(req, server.reads_images)
                with server._lock:
                    if seen is not None:  # the check before a run, answered as a model would
                        server.vision_checks.append(req)
                        act = seen
                    else:
                        server.requests.append(req)
                        act = server._next(req)
                if req.protocol == "other":
                    self._reply(404, {"error": {"code": 404, "message": "not found"}})
                    return
                if act.kind == "slow":
                    time.sleep(act.delay_s)
                if act.kind == "trickle":
                    self._trickle(_sse(req, act, server.model_id) if req.stream else
                                  json.dumps(_ok_body(req, act, server.model_id)).encode(), act.delay_s,
                                  "text/event-stream" if req.stream else "application/json")
                    return
                if act.kind == "echo_headers":
                    act = Act("text", text="0\n" + json.dumps(req.headers))
                if act.kind == "status":
                    headers = {"Retry-After": act.retry_after} if act.retry_after is not None else {}
                    if act.location:
                        headers["Location"] = act.location
                    self._reply(act.status, _error_body(req.protocol, act.status, act.message), headers)
                    return
                if act.kind == "gzip":  # a compressed reply (a bomb would be small here, huge unpacked)
                    data = gzip.compress(json.dumps(_ok_body(req, Act("text", text=act.text), server.model_id)).encode())
                    try:
                        self.send_response(200)
                        self.send_header("Content-Type", "application/json")
                        self.send_header("Content-Encoding", "gzip")
                        self.send_header("Content-Length", str(len(data)))
                        self.end_headers()
                        self.wfile.write(data)
                    except (BrokenPipeError, ConnectionResetError):
                        pass
                    return
                if act.kind == "empty_stream" and req.stream:  # llama-cpp-python's answer to a request it rejects
                    self._raw(200, b"", "text/event-stream")
                    return
                if act.kind == "html":
                    self._raw(200, b"<html><body><h1>Welcome to nginx!</h1></body></html>", "text/html")
                    return
                if act.kind == "endless":
                    self._endless(act.size)
                    return
                if act.kind == "drip":
                    self._drip(_sse(req, act, server.model_id).split(b"\n\n"), act.delay_s)
                    return
                if act.kind == "wrong_types":
                    self._reply(200, _wrong_types(req.protocol))
                    return
                if act.kind == "huge":
                    act = Act("text", text="1" + " x" * (act.size // 2))
                if req.stream:
                    self._raw(200, _sse(req, act, server.model_id), "text/event-stream")
                    return
                self._reply(200, _ok_body(req, act, server.model_id))

            def _raw(self, code: int, data: bytes, content_type: str) -> None:
                try:
                    self.send_response(code)
                    self.send_header("Content-Type", content_type)
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):
                    pass

            def _chunked_head(self, content_type: str) -> None:
                self.close_connection = True
                self.send_response(200)
                self.send_header("Content-Type", content_type)
                self.send_header("Transfer-Encoding", "chunked")
                self.end_headers()

            def _chunk(self, data: bytes) -> None:
                self.wfile.write(f"{len(data):x}\r\n".encode() + data + b"\r\n")
                self.wfile.flush()

            def _drip(self, events: list[bytes], every_s: float) -> None:
                events = [e + b"\n\n" for e in events if e]
                k = 0
                try:
                    self._chunked_head("text/event-stream")
                    for e in events:
                        self._chunk(e)
                        k += 1
                        time.sleep(every_s)
                    self.wfile.write(b"0\r\n\r\n")
                    k = len(events)
                except (BrokenPipeError, ConnectionResetError):  # the client left: a real server stops generating
                    pass
                with server._lock:
                    server.trickled.append((k, len(events)))

            def _endless(self, limit: int) -> None:
                piece = b"data: " + b"x" * 65536 + b"\n"
                sent = 0
                try:
                    self._chunked_head("application/json")
                    while sent < limit:
                        self._chunk(piece)
                        sent += len(piece)
                except (BrokenPipeError, ConnectionResetError):  # the client left, as it must
                    pass
                with server._lock:
                    server.endless_sent.append(sent)

        self._httpd = ThreadingHTTPServer((self.host, 0), Handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.02},
                                        daemon=True)

    def _next(self, req: Request) -> Act:
        if callable(self.script):
            return self.script(req)
        if self._i < len(self.script):
            act = self.script[self._i]
            self._i += 1
            return act
        return self.default

    @property
    def port(self) -> int:
        return int(self._httpd.server_address[1])

    def url(self, protocol: str) -> str:
        """The base_url each SDK wants: OpenAI's includes /v1, the others do not."""
        root = f"http://{self.host}:{self.port}"
        return root + "/v1" if protocol == "openai" else root

    def settled(self, what: Callable[[], object], within_s: float = 10.0) -> None:
        """Wait (at most ``within_s``) until ``what()`` is true: a handler thread finishing after
        its client left."""
        end = time.monotonic() + within_s
        while not what() and time.monotonic() < end:
            time.sleep(0.02)

    def posts(self) -> list[Request]:
        return [r for r in self.requests if r.method == "POST"]

    def __enter__(self) -> FakeVlmServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()


def _error_body(protocol: str, code: int, message: str = "") -> dict[str, Any]:
    message = message or f"fake error {code}"
    if protocol == "gemini":
        status = {429: "RESOURCE_EXHAUSTED", 500: "INTERNAL", 503: "UNAVAILABLE", 401: "UNAUTHENTICATED",
                  403: "PERMISSION_DENIED", 400: "INVALID_ARGUMENT"}.get(code, "UNKNOWN")
        return {"error": {"code": code, "message": message, "status": status}}
    if protocol == "anthropic":
        kind = {429: "rate_limit_error", 500: "api_error", 529: "overloaded_error", 401: "authentication_error",
                400: "invalid_request_error"}.get(code, "api_error")
        return {"type": "error", "error": {"type": kind, "message": message}}
    return {"error": {"message": message, "type": "server_error", "code": code}}


def _vision_answer(req: Request, reads_images: bool) -> Act | None:
    """For the vision check's question (:data:`vlmexplore.vlm.vision.QUESTION`): the number drawn in
    its image (found by drawing each candidate number the same way), or, for a text-only model, prose."""
    from vlmexplore.vlm.vision import QUESTION, number_image

    msgs = req.messages() if req.protocol != "other" else []
    if len(msgs) != 1 or not any(k == "text" and v == QUESTION for k, v in msgs[0]["parts"]):
        return None
    images = [v for k, v in msgs[0]["parts"] if k == "image"]
    if reads_images and images:
        for n in range(0, 1000):
            if images[0] == number_image(n):
                return text(str(n))
    return text("I cannot see any image, but here is a poem about numbers.")


def _wrong_types(protocol: str) -> dict[str, Any]:
    """The protocol's fields, each of the wrong type."""
    if protocol == "gemini":
        return {"candidates": [{"content": {"role": "model", "parts": 7}}], "usageMetadata": "many"}
    if protocol == "openai":
        return {"id": 5, "object": "chat.completion", "choices": "abc", "usage": [1, 2]}
    return {"id": "msg", "type": "message", "role": "assistant", "content": 7, "stop_reason": 3, "usage": "x"}


def _sse(req: Request, act: Act, model: str) -> bytes:
    """The OpenAI streaming answer: one chunk per word, the finish, the usage if asked, [DONE]."""
    body = _ok_body(req, act, model)
    msg = body["choices"][0]["message"]
    base = {"id": "chatcmpl-fake", "object": "chat.completion.chunk", "created": 0, "model": model}
    chunks: list[dict[str, Any]] = [{**base, "choices": [{"index": 0, "delta": {"role": "assistant", "content": ""},
                                                          "finish_reason": None}]}]
    if msg.get("refusal"):
        chunks.append({**base, "choices": [{"index": 0, "delta": {"refusal": msg["refusal"]}, "finish_reason": None}]})
    content = msg.get("content") or ""
    words = content.split(" ") if len(content) < 5000 else [content]  # a huge reply goes in one piece
    for i, w in enumerate(words if msg.get("content") else []):
        piece = w if i == 0 else " " + w
        chunks.append({**base, "choices": [{"index": 0, "delta": {"content": piece}, "finish_reason": None}]})
    chunks.append({**base, "choices": [{"index": 0, "delta": {}, "finish_reason": "stop"}]})
    if (req.body.get("stream_options") or {}).get("include_usage"):
        chunks.append({**base, "choices": [], "usage": body["usage"]})
    return b"".join(b"data: " + json.dumps(c).encode() + b"\n\n" for c in chunks) + b"data: [DONE]\n\n"


def _ok_body(req: Request, act: Act, model: str) -> dict[str, Any]:
    t_in = _tokens(req)
    reply = "" if act.kind == "empty" else act.text
    t_out = max(1, len(reply) // 4) if reply else 0
    if act.kind == "tokens":
        t_in, t_out = act.usage
    if req.protocol == "gemini":
        usage = {"promptTokenCount": t_in, "candidatesTokenCount": t_out, "totalTokenCount": t_in + t_out}
        if act.kind == "refuse":
            return {"candidates": [{"finishReason": "SAFETY", "index": 0}], "usageMetadata": usage,
                    "modelVersion": model}
        return {"candidates": [{"content": {"role": "model", "parts": [{"text": reply}]},
                                "finishReason": "STOP", "index": 0}],
                "usageMetadata": usage, "modelVersion": model}
    if req.protocol == "openai":
        msg: dict[str, Any] = {"role": "assistant", "content": reply}
        if act.kind == "refuse":
            msg = {"role": "assistant", "content": None, "refusal": "I can't help with that."}
        return {"id": "chatcmpl-fake", "object": "chat.completion", "created": 0, "model": model,
                "choices": [{"index": 0, "message": msg, "finish_reason": "stop"}],
                "usage": {"prompt_tokens": t_in, "completion_tokens": t_out, "total_tokens": t_in + t_out}}
    # anthropic
    if act.kind == "refuse":
        return {"id": "msg_fake", "type": "message", "role": "assistant", "model": model, "content": [],
                "stop_reason": "refusal", "stop_sequence": None,
                "usage": {"input_tokens": t_in, "output_tokens": 0}}
    content = [{"type": "text", "text": reply}] if reply else []
    return {"id": "msg_fake", "type": "message", "role": "assistant", "model": model, "content": content,
            "stop_reason": "end_turn", "stop_sequence": None,
            "usage": {"input_tokens": t_in, "output_tokens": t_out}}
