"""One persistent chat per episode, kept by us (so a retry never loses it).

- The history is a list of :class:`~vlmexplore.vlm.chat.Turn`; each request sends all of it.
  Unlike the paper's code (a new chat on every retry), a failed request is retried with the same
  history; a request that fails for good is taken back out, so the chat stays user/model/user...
- Cost bound: only the ``keep_images_turns`` most recent user turns that carry images keep them;
  older ones keep their text, and each image becomes the text ``[image omitted]``
  (``0`` keeps every image, as the paper).
- Faults: each request has a timeout (``vlm.timeout_s``); timeouts, network errors, 5xx and 429 are
  retried up to ``vlm.max_retries`` times with exponential backoff (``backoff_s`` x 2^k, at most
  ``backoff_max_s``), waiting at least what Retry-After asks (a Retry-After beyond
  ``backoff_max_s`` gives up at once). Refusals and other 4xx are not retried; a refused key (401/403)
  disables the provider for the rest of the episode.
- An empty reply is a reply (text ``""``): the selector treats it as unreadable.
- Time: :attr:`AskResult.latency_s` is what the robot waited: every call's latency plus every
  backoff delay. With a simulated provider (replay) the delays are counted but not slept.
- Every attempt is recorded (:mod:`vlmexplore.vlm.record`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vlmexplore.core.config import VlmConfig
from vlmexplore.vlm.chat import (
    AuthError,
    EmptyReply,
    ImagePart,
    Part,
    ProviderError,
    RateLimited,
    Reply,
    TextPart,
    Turn,
    scrub,
)
from vlmexplore.vlm.providers.base import Provider
from vlmexplore.vlm.record import ExchangeLog

log = logging.getLogger(__name__)

OMITTED = "[image omitted]"
EMPTY_PLACEHOLDER = "(empty reply)"


@dataclass
class AskResult:
    reply: Reply | None  # None: no usable answer (error says why)
    error: ProviderError | None = None
    calls: int = 0
    latency_s: float = 0.0
    tokens_in: int = 0
    tokens_out: int = 0
    events: list[dict[str, Any]] = field(default_factory=list)


class ChatSession:
    def __init__(self, provider: Provider, cfg: VlmConfig, record_dir: Path | None = None,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.provider = provider
        self.cfg = cfg
        self.history: list[Turn] = []
        self.pending_notes: list[str] = []
        self.disabled: str = ""  # why the provider is off for the rest of the episode
        self._sleep = sleep
        self.log = ExchangeLog(record_dir, provider.secrets(), provider.name, provider.model)
        self.totals = {"calls": 0, "latency_s": 0.0, "tokens_in": 0, "tokens_out": 0, "failures": 0}

    # -- the chat ---------------------------------------------------------------------------------

    def note(self, text: str) -> None:
        """A short text that goes at the head of the next user turn (an outcome, a fallback)."""
        self.pending_notes.append(text)

    def view(self) -> list[Turn]:
        """The history as sent: images kept only in the most recent ``keep_images_turns`` turns."""
        k = self.cfg.keep_images_turns
        if k <= 0:
            return list(self.history)
        with_images = [i for i, t in enumerate(self.history) if t.role == "user" and t.n_images]
        keep = set(with_images[-k:])
        out = []
        for i, t in enumerate(self.history):
            if t.n_images and i not in keep:
                out.append(Turn(t.role, [TextPart(OMITTED) if isinstance(p, ImagePart) else p for p in t.parts]))
            else:
                out.append(t)
        return out

    def _secrets(self) -> list[str]:
        return self.provider.secrets()

    def _delay(self, attempt: int, err: ProviderError) -> float | None:
        """Seconds to wait before retry ``attempt`` (1-based), or None to give up."""
        base = min(self.cfg.backoff_max_s, self.cfg.backoff_s * (2 ** (attempt - 1)))
        if isinstance(err, RateLimited) and err.retry_after is not None:
            if err.retry_after > self.cfg.backoff_max_s:
                return None
            return max(base, err.retry_after)
        return base

    def ask(self, parts: list[Part], step: int, kind: str = "decision") -> AskResult:
        """Add a user turn, send the chat, append and return the reply (or why there is none)."""
        res = AskResult(reply=None)
        if self.disabled:
            res.error = AuthError(self.disabled)
            res.events.append({"event": "provider_disabled", "kind": kind, "message": self.disabled})
            return res
        notes, self.pending_notes = self.pending_notes, []
        head: list[Part] = [TextPart("\n".join(notes))] if notes else []
        self.history.append(Turn("user", head + list(parts)))
        attempts = 1 + max(0, self.cfg.max_retries)
        for attempt in range(1, attempts + 1):
            sent = self.view()
            reply: Reply | None = None
            err: ProviderError | None = None
            try:
                reply = self.provider.send(sent, self.cfg.timeout_s)
            except EmptyReply as exc:
                reply = Reply("", 0, 0, exc.latency_s, self.provider.model, "empty")
                err = exc
            except ProviderError as exc:
                err = exc
            res.calls += 1
            # Rounded as recorded, so that a replay adds up to the very same simulated wait.
            lat = round(reply.latency_s if reply is not None else (err.latency_s if err else 0.0), 6)
            res.latency_s += lat
            recorded_reply = None if isinstance(err, EmptyReply) else reply
            if reply is not None:
                self.log.write(step=step, kind=kind, attempt=attempt, sent=sent, timeout_s=self.cfg.timeout_s,
                               reply=recorded_reply, error=err)
                res.tokens_in += reply.tokens_in
                res.tokens_out += reply.tokens_out
                text = reply.text if reply.text.strip() else EMPTY_PLACEHOLDER
                self.history.append(Turn("model", [TextPart(text)]))
                if err is not None:
                    res.events.append({"event": "empty_reply", "kind": kind, "attempt": attempt,
                                       "message": scrub(str(err), self._secrets())})
                res.reply = reply
                break
            assert err is not None
            msg = scrub(str(err), self._secrets())
            ev: dict[str, Any] = {"event": "fault", "kind": kind, "error": err.kind, "attempt": attempt,
                                  "message": msg, "latency_s": round(lat, 3)}
            if isinstance(err, RateLimited):
                ev["retry_after_s"] = err.retry_after
            res.events.append(ev)
            log.warning("VLM %s request failed (%s, attempt %d/%d): %s", kind, err.kind, attempt, attempts, msg)
            res.error = err
            delay: float | None = None
            if isinstance(err, AuthError):
                self.disabled = f"the provider refused the key ({msg})"
            elif err.retryable and attempt < attempts:
                delay = self._delay(attempt, err)
                delay = None if delay is None else round(delay, 6)
                if delay is None:
                    res.events.append({"event": "give_up", "kind": kind,
                                       "reason": "Retry-After beyond backoff_max_s",
                                       "retry_after_s": getattr(err, "retry_after", None)})
            self.log.write(step=step, kind=kind, attempt=attempt, sent=sent, timeout_s=self.cfg.timeout_s,
                           reply=None, error=err, delay_s=delay or 0.0)
            if delay is None:
                break
            res.events.append({"event": "retry", "kind": kind, "attempt": attempt + 1, "delay_s": round(delay, 3)})
            res.latency_s += delay
            if not self.provider.simulated and delay > 0:
                self._sleep(delay)
        if res.reply is None:
            self.history.pop()  # the chat stays user/model alternating; the notes go with the next turn
            self.pending_notes = notes + self.pending_notes
            self.totals["failures"] += 1
        self.totals["calls"] += res.calls
        self.totals["latency_s"] += res.latency_s
        self.totals["tokens_in"] += res.tokens_in
        self.totals["tokens_out"] += res.tokens_out
        return res

    def close(self) -> None:
        self.log.close()
        try:
            self.provider.close()
        except Exception:  # noqa: BLE001
            pass
