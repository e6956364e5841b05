"""One persistent chat per episode, with the paper's code's failure handling as named options.

- The history is a list of :class:`~vlmexplore.vlm.chat.Turn`; each request sends all of it.
- Cost bound: only the ``keep_images_turns`` most recent user turns that carry images keep them;
  older ones keep their text, and each image becomes the text ``[image omitted]``
  (``0`` keeps every image, as the paper).
- Attempts: a question is sent at most ``vlm.max_attempts`` times. Which faults are retried is
  ``vlm.retry_errors``: ``transient`` (timeouts, network errors, 5xx, 429) or ``all`` (any error, a
  refusal and a refused key included: the paper's code, whose ``safe_send`` catches everything).
  An empty reply is an unreadable answer, or with ``vlm.empty_reply = retry`` an error that is
  retried (the paper's code).
- Delays: ``retry_delay_s`` x ``retry_backoff``^k, at most ``retry_delay_max_s``, and at least
  what a Retry-After asks (one beyond ``retry_delay_max_s`` gives up at once). The paper's code:
  5 s, factor 1.
- ``vlm.retry_new_chat``: a retry starts a new chat that holds only the question being retried,
  so the episode's history is lost from then on (the paper's code). Otherwise (``default``) a
  retry resends the same history, and a question that fails for good is taken back out, so the
  chat stays user/model/user...
- Deadlines: each request must end within ``vlm.timeout_s`` in all (the provider's HTTP client
  enforces it on every socket operation), and a whole question, retries, delays and a corrective
  turn included, within the ``budget_s`` the selector gives (``vlm.decision_timeout_s`` per decision).
  Both count what the robot waits (:attr:`AskResult.latency_s`), so a replay gives up at the same
  point as the recorded run.
- Context: a 400 that says the request exceeds the model's context
  (:class:`~vlmexplore.vlm.chat.ContextOverflow`) cuts the chat to the question being asked (a
  fresh chat with the current map) and sends it once more, whatever ``max_attempts`` says; the
  ``context_reset`` event and count record it. ``vlm.max_chat_tokens`` bounds the chat before it
  is sent: the oldest turns are dropped (in user/model pairs) while the estimate
  (:func:`estimate_tokens`) is over it.
- A refused key (401/403) that is not retried disables the provider for the rest of the episode.
- Time: :attr:`AskResult.latency_s` is what the robot waited: every call's latency plus every
  retry delay. With a simulated provider (replay) the delays are counted, not slept; otherwise
  they are slept with the injected ``sleep`` (tests pass one that does not wait).
- Secrets: a reply is scrubbed of the key (and base-URL credentials) before anything keeps it,
  so a server that echoes the request's headers cannot put the key in a record or a reasoning.
- Every attempt is recorded (:mod:`vlmexplore.vlm.record`), with the model the provider is using
  by then, and counted (:class:`~vlmexplore.vlm.counts.VlmCounts`, shared with the selector).
  Faults are logged as warnings, or, in a replay, as info lines that say they are replayed.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vlmexplore.core.config import VlmConfig
from vlmexplore.util.redact import redact
from vlmexplore.vlm.chat import (
    AuthError,
    BadReply,
    ContextOverflow,
    EmptyReply,
    ImagePart,
    Part,
    ProviderError,
    ProviderTimeout,
    RateLimited,
    Reply,
    TextPart,
    Turn,
)
from vlmexplore.vlm.counts import VlmCounts
from vlmexplore.vlm.providers.base import Provider
from vlmexplore.vlm.record import ExchangeLog

log = logging.getLogger(__name__)

OMITTED = "[image omitted]"
EMPTY_PLACEHOLDER = "(empty reply)"
IMAGE_TOKENS = 768  # the estimate for one image (a 768 px map is about this many for Qwen2.5-VL; Gemini counts 258)


def estimate_tokens(turns: list[Turn]) -> int:
    """A rough size of a request in tokens: 4 characters of text a token, :data:`IMAGE_TOKENS`
    an image (for ``vlm.max_chat_tokens``; servers count their own way)."""
    return sum(sum(len(p.text) for p in t.parts if isinstance(p, TextPart)) // 4 + 1 + IMAGE_TOKENS * t.n_images
               for t in turns)


def wall_sleep(seconds: float) -> None:
    """The wait between retries with a real provider (tests replace it)."""
    time.sleep(seconds)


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
                 sleep: Callable[[float], None] | None = None) -> None:
        self.provider = provider
        self.cfg = cfg
        self.history: list[Turn] = []
        self.pending_notes: list[str] = []
        self.disabled: str = ""  # why the provider is off for the rest of the episode
        self._sleep = sleep if sleep is not None else wall_sleep
        self.log = ExchangeLog(record_dir, provider.secrets(), provider.name, provider.model)
        self.counts = VlmCounts()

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

    def _fit(self, kind: str, res: AskResult) -> list[Turn]:
        """The history as sent, its oldest turns dropped while it is over ``vlm.max_chat_tokens``."""
        sent = self.view()
        budget = self.cfg.max_chat_tokens
        if budget <= 0 or estimate_tokens(sent) <= budget:
            return sent
        dropped = 0
        while len(self.history) > 2 and estimate_tokens(sent) > budget:
            del self.history[:2]  # a user turn and the model's reply: the chat stays user/model/user...
            dropped += 2
            sent = self.view()
        if dropped:
            self.counts.trimmed_turns += dropped
            res.events.append({"event": "trimmed", "kind": kind, "turns": dropped, "budget": budget})
        return sent

    def _secrets(self) -> list[str]:
        return self.provider.secrets()

    def _delay(self, attempt: int, err: ProviderError) -> float | None:
        """Seconds to wait before retry ``attempt`` (1-based), or None to give up."""
        c = self.cfg
        base = min(c.retry_delay_max_s, c.retry_delay_s * (c.retry_backoff ** (attempt - 1)))
        if isinstance(err, RateLimited) and err.retry_after is not None:
            if err.retry_after > c.retry_delay_max_s:
                return None
            return max(base, err.retry_after)
        return base

    def _retryable(self, err: ProviderError) -> bool:
        if isinstance(err, EmptyReply):
            return self.cfg.empty_reply == "retry"
        return self.cfg.retry_errors == "all" or err.retryable

    def _warn(self, msg: str, *args: Any) -> None:
        if self.provider.simulated:
            log.info("replayed: " + msg, *args)
        else:
            log.warning(msg, *args)

    def ask(self, parts: list[Part], step: int, kind: str = "decision", budget_s: float = math.inf) -> AskResult:
        """Add a user turn, send the chat, append and return the reply (or why there is none).

        ``budget_s``: seconds of waiting this question may take in all (requests and delays)."""
        res = AskResult(reply=None)
        if self.disabled:
            res.error = AuthError(self.disabled)
            res.events.append({"event": "provider_disabled", "kind": kind, "message": self.disabled})
            return res
        notes, self.pending_notes = self.pending_notes, []
        head: list[Part] = [TextPart("\n".join(notes))] if notes else []
        turn = Turn("user", head + list(parts))
        self.history.append(turn)
        attempts = max(1, self.cfg.max_attempts)
        secrets = self._secrets()
        attempt = 0
        reset = False  # the chat was cut to this question after a context overflow (once a question)
        while attempt < attempts:
            attempt += 1
            left = budget_s - res.latency_s
            if left <= 0:
                res.error = ProviderTimeout(f"the decision's time limit (vlm.decision_timeout_s) ran out after "
                                            f"{res.calls} request(s)")
                res.events.append({"event": "give_up", "kind": kind, "reason": "decision_timeout"})
                break
            timeout = min(self.cfg.timeout_s, left)
            sent = self._fit(kind, res)
            reply: Reply | None = None
            err: ProviderError | None = None
            try:
                reply = self.provider.send(sent, timeout)
            except EmptyReply as exc:
                err = exc
                if self.cfg.empty_reply != "retry":
                    reply = Reply("", 0, 0, exc.latency_s, self.provider.model, "empty")
            except ProviderError as exc:
                err = exc
            if reply is not None:
                reply.text = redact(reply.text, secrets)  # a reply that echoes the key keeps none of it
            res.calls += 1
            self.log.model = self.provider.model  # the model the check or a request has named by now
            # Rounded as recorded, so that a replay adds up to the very same simulated wait.
            lat = round(reply.latency_s if reply is not None else (err.latency_s if err else 0.0), 6)
            res.latency_s += lat
            if reply is not None:
                recorded_reply = None if isinstance(err, EmptyReply) else reply
                self.log.write(step=step, kind=kind, attempt=attempt, sent=sent, timeout_s=timeout,
                               reply=recorded_reply, error=err)
                res.tokens_in += reply.tokens_in
                res.tokens_out += reply.tokens_out
                text = reply.text if reply.text.strip() else EMPTY_PLACEHOLDER
                self.history.append(Turn("model", [TextPart(text)]))
                if err is not None:
                    res.events.append({"event": "empty_reply", "kind": kind, "attempt": attempt,
                                       "message": redact(str(err), secrets)})
                res.reply = reply
                res.error = None
                break
            assert err is not None
            self.counts.failed_requests += 1
            self.counts.bad_replies += isinstance(err, BadReply)
            msg = redact(str(err), secrets)
            ev: dict[str, Any] = {"event": "fault", "kind": kind, "error": err.kind, "attempt": attempt,
                                  "message": msg, "latency_s": round(lat, 3)}
            if isinstance(err, RateLimited):
                ev["retry_after_s"] = err.retry_after
            res.events.append(ev)
            self._warn("VLM %s request failed (%s, attempt %d/%d): %s", kind, err.kind, attempt, attempts, msg)
            res.error = err
            if isinstance(err, ContextOverflow) and not reset and len(self.history) > 1:
                # The chat outgrew the model's context: a fresh chat holding only this question, sent once more.
                reset = True
                attempts += 1
                self.log.write(step=step, kind=kind, attempt=attempt, sent=sent, timeout_s=timeout,
                               reply=None, error=err)
                dropped = len(self.history) - 1
                self.history = [turn]
                self.counts.context_resets += 1
                res.events.append({"event": "context_reset", "kind": kind, "attempt": attempt + 1,
                                   "turns_dropped": dropped})
                continue
            delay: float | None = None
            retry = self._retryable(err) and attempt < attempts
            if isinstance(err, AuthError) and not retry:
                self.disabled = f"the provider refused the key ({msg})"
            elif retry:
                delay = self._delay(attempt, err)
                delay = None if delay is None else round(delay, 6)
                if delay is None:
                    res.events.append({"event": "give_up", "kind": kind,
                                       "reason": "Retry-After beyond retry_delay_max_s",
                                       "retry_after_s": getattr(err, "retry_after", None)})
                elif res.latency_s + delay >= budget_s:
                    res.events.append({"event": "give_up", "kind": kind, "reason": "decision_timeout"})
                    delay = None
            self.log.write(step=step, kind=kind, attempt=attempt, sent=sent, timeout_s=timeout,
                           reply=None, error=err, delay_s=delay or 0.0)
            if delay is None:
                break
            self.counts.retries += 1
            res.events.append({"event": "retry", "kind": kind, "attempt": attempt + 1, "delay_s": round(delay, 3)})
            res.latency_s += delay
            if not self.provider.simulated and delay > 0:
                self._sleep(delay)
            if self.cfg.retry_new_chat:
                # The paper's code: a new chat with no history, holding only the question retried.
                self.history = [turn]
                self.counts.new_chats += 1
                res.events.append({"event": "new_chat", "kind": kind, "attempt": attempt + 1})
        if res.reply is None:
            if self.history and self.history[-1] is turn:
                self.history.pop()  # the chat stays user/model alternating; the notes go with the next turn
            self.pending_notes = notes + self.pending_notes
            self.counts.unanswered += 1
        c = self.counts
        c.requests += res.calls
        c.wait_s += res.latency_s
        c.tokens_in += res.tokens_in
        c.tokens_out += res.tokens_out
        return res

    def close(self) -> None:
        self.log.close()
        try:
            self.provider.close()
        except Exception:  # noqa: BLE001
            pass
