"""What a VLM cost and how its answers went, counted in one place (:class:`VlmCounts`).

The chat session counts requests and what happened to them; the selector counts decisions and
how each was made. ``result.json`` (under ``vlm``, and its ``vlm_*`` fields), the summary line of
``explore`` (``runner/episode.py``'s ``vlm_summary``, from ``result.json``'s ``vlm``),
``vlm/summary.json`` and ``decisions score`` all read these numbers, so they agree with each other
and with ``vlm/exchanges.jsonl`` (one line per request).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields


@dataclass
class VlmCounts:
    # decisions (the selector)
    decisions: int = 0  # questions put to the model (2+ candidates)
    answered: int = 0  # choices the model made, first time or after the corrective turn
    corrected: int = 0  # ... of which after a corrective turn
    fallbacks: int = 0  # choices the fallback selector made instead
    blacklisted_all: int = 0  # unreadable answers met by blacklisting every candidate (the paper's rule)
    skipped_forced: int = 0  # one candidate: no request
    unreadable_replies: int = 0  # replies whose number could not be read (empty, prose, out of range)
    selector_errors: int = 0  # unexpected failures inside the selector (each fell back)
    # requests (the session)
    requests: int = 0  # every request sent, retries and corrective turns included
    failed_requests: int = 0  # requests that brought no reply (faults, bad replies)
    bad_replies: int = 0  # replies that were not an answer of the protocol (HTML, wrong types, over the size cap)
    retries: int = 0  # requests sent again after a fault
    context_resets: int = 0  # chats cut to the current question after the server said the context was exceeded
    trimmed_turns: int = 0  # old turns dropped to keep a request within vlm.max_chat_tokens
    new_chats: int = 0  # retries in a new chat (vlm.retry_new_chat)
    unanswered: int = 0  # questions that got no reply after every attempt
    tokens_in: int = 0
    tokens_out: int = 0
    wait_s: float = 0.0  # what the robot waited: every request and every retry delay

    @property
    def invalid_replies(self) -> int:
        """Replies that could not be used: unreadable answers and bad replies."""
        return self.unreadable_replies + self.bad_replies

    def as_dict(self) -> dict[str, int | float]:
        out: dict[str, int | float] = asdict(self)
        out["wait_s"] = round(self.wait_s, 3)
        out["invalid_replies"] = self.invalid_replies
        return out

    def minus(self, before: VlmCounts) -> VlmCounts:
        """What was counted since ``before`` (a copy taken earlier): one decision's counts."""
        return VlmCounts(**{f.name: getattr(self, f.name) - getattr(before, f.name) for f in fields(self)})

    def copy(self) -> VlmCounts:
        return VlmCounts(**asdict(self))

