"""The ``vlm`` selector: a VLM picks the frontier (paper Section III-C).

At a decision point: render the annotated map, capture one image facing each frontier
(``ctx.capture(i)`` turns the robot), send text + map + frontier images in the paper's order in
the episode's one chat, read the number off the reply (``vlm.parser``: ``strict`` is the paper's
code's ``int(first line)``, ``forgiving`` reads a number dressed in markup).

An unreadable or out-of-range reply (or an empty one, unless ``vlm.empty_reply = retry``):

- ``vlm.invalid_reply_rule = "fallback"`` (ours): one corrective turn in the same chat if
  ``vlm.corrective_turn``, then the fallback selector (``nearest``) for this decision;
- ``vlm.invalid_reply_rule = "blacklist_all"`` (the paper's code, preset ``paper``): the choice is
  ``Choice(index=-1, reason="blacklist_all")``: **the explorer must blacklist every candidate
  of this decision** and go on (the paper's code does exactly that).

A question the provider never answers (timeouts, 5xx, 429 after the retries; a refusal; a refused
key; the decision's time limit ``vlm.decision_timeout_s``):

- ``vlm.on_error = "fallback"`` (``default``): the fallback's choice for this decision, ``fallback=True``;
- ``vlm.on_error = "stop"`` (``paper``: the exception left after its retries ended the run): raises
  :class:`~vlmexplore.vlm.chat.VlmError`, an ``EpisodeStop`` whose termination is ``vlm_error``.

Every fault, retry, new chat, context reset, corrective turn and fallback is in ``Choice.events``.
``Choice.latency_s`` is what the robot must wait (the calls and the retry delays),
``tokens_in``/``tokens_out``/``calls`` what it cost. Everything is counted in one
:class:`~vlmexplore.vlm.counts.VlmCounts`, :attr:`VlmSelector.counts` (shared with the chat
session): :meth:`VlmSelector.summary` gives it whole, and each decision's own counts go into its
line of ``decisions.jsonl`` as ``Choice.record["vlm_counts"]``. An unexpected failure inside the
selector falls back (``fallback:selector_error``) and is counted there too.

:func:`make_selector` checks the provider before the episode starts
(:func:`vlmexplore.vlm.preflight.check`): an unreachable server, an unknown model or a refused key
is one line naming the flag to fix, before the robot moves.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord, Selector
from vlmexplore.draw.strip import save_strip
from vlmexplore.util.printable import printable
from vlmexplore.util.redact import redact
from vlmexplore.vlm.chat import EmptyReply, ImagePart, TextPart, VlmError
from vlmexplore.vlm.counts import VlmCounts
from vlmexplore.vlm.parse import PARSERS, parse
from vlmexplore.vlm.preflight import check
from vlmexplore.vlm.prompt import corrective_text, decision_parts, load_prompt, prompt_pngs
from vlmexplore.vlm.providers import Provider, make_provider
from vlmexplore.vlm.providers.base import ProviderSetupError
from vlmexplore.vlm.session import ChatSession

log = logging.getLogger(__name__)


def _make_fallback(cfg: Config, rng: np.random.Generator) -> Selector:
    name = cfg.vlm.fallback or "nearest"
    if name == "vlm":
        raise ProviderSetupError("vlm.fallback cannot be 'vlm'")
    from vlmexplore.runner.registry import UnknownName, selector_factory

    try:
        sel: Selector = selector_factory(name)(cfg, rng, None)
        return sel
    except UnknownName:
        raise ProviderSetupError(f"unknown vlm.fallback selector {name!r}") from None


CHOICES = {
    "invalid_reply_rule": ("fallback", "blacklist_all"),
    "parser": tuple(PARSERS),
    "on_error": ("fallback", "stop"),
    "retry_errors": ("transient", "all"),
    "empty_reply": ("invalid", "retry"),
}


def _check_choices(vcfg: Any) -> None:
    for key, allowed in CHOICES.items():
        value = getattr(vcfg, key)
        if value not in allowed:
            raise ProviderSetupError(f"vlm.{key} must be one of {', '.join(allowed)}; got {value!r}")
    if not vcfg.decision_timeout_s > 0:
        raise ProviderSetupError(f"vlm.decision_timeout_s must be positive, got {vcfg.decision_timeout_s}")


class VlmSelector:
    name = "vlm"

    def __init__(self, cfg: Config, rng: np.random.Generator, out_dir: Path | None = None,
                 provider: Provider | None = None, sleep: Callable[[float], None] | None = None) -> None:
        self.cfg = cfg
        self.vcfg = cfg.vlm
        _check_choices(self.vcfg)
        self.prompt = load_prompt(self.vcfg.prompt)
        self.fallback = _make_fallback(cfg, rng)
        self.provider = provider if provider is not None else make_provider(self.vcfg)
        self.out_dir = out_dir
        record_dir = out_dir / "vlm" if (out_dir is not None and self.vcfg.record) else None
        self.session = ChatSession(self.provider, self.vcfg, record_dir, sleep=sleep)
        self.replay_of = str(getattr(self.provider, "source", "")) if self.provider.simulated else ""
        if self.replay_of:
            log.info("VLM answers are a replay of %s (no network)", self.replay_of)
        self.counts: VlmCounts = self.session.counts  # one set of counts, the session's and the selector's
        self._asked: dict[int, str] = {}  # step -> how the choice was made (for outcome notes)

    # -- the decision -------------------------------------------------------------------------

    def _fallback(self, ctx: DecisionContext, cause: str, base: Choice, error: str = "") -> Choice:
        """The fallback selector's choice; with ``vlm.on_error = stop`` a provider failure (any cause
        but an unreadable reply) ends the episode instead."""
        if self.vcfg.on_error == "stop" and cause != "invalid_reply":
            raise VlmError(f"VLM decision at step {ctx.step} failed ({cause}"
                           f"{': ' + error if error else ''}); vlm.on_error is 'stop'")
        fb = self.fallback.choose(ctx)
        self.counts.fallbacks += 1
        base.events.append({"event": "fallback", "cause": cause, "selector": self.fallback.name, "index": fb.index})
        if self.provider.simulated:
            log.info("replayed: VLM decision at step %d fell back to %s (%s)", ctx.step, self.fallback.name, cause)
        else:
            log.warning("VLM decision at step %d fell back to %s (%s)", ctx.step, self.fallback.name, cause)
        base.index = fb.index
        base.reason = f"fallback:{cause}"
        base.reasoning = fb.reasoning
        base.fallback = True
        self._asked[ctx.step] = f"chosen by the {self.fallback.name} rule because no usable answer came ({cause})"
        return base

    def _account(self, choice: Choice, res: Any) -> None:
        choice.latency_s += res.latency_s
        choice.tokens_in += res.tokens_in
        choice.tokens_out += res.tokens_out
        choice.calls += res.calls
        choice.events.extend(res.events)

    def choose(self, ctx: DecisionContext) -> Choice:
        shots: dict[int, np.ndarray] = {}

        def capture(i: int) -> np.ndarray:
            shots[i] = ctx.capture(i)
            return shots[i]

        before = self.counts.copy()
        try:
            choice = self._decide(replace(ctx, capture=capture))
        except (VlmError, UserError):
            raise
        except Exception as exc:  # noqa: BLE001 - a bug or an input nobody foresaw: fall back, counted
            self.counts.selector_errors += 1
            log.warning("VLM selector failed at step %d (%s: %s)", ctx.step, type(exc).__name__,
                        printable(str(exc))[:200])
            choice = Choice(index=-1, reason="vlm", events=[{"event": "selector_error", "error": type(exc).__name__}])
            choice = self._fallback(ctx, "selector_error", choice)
        choice.record["vlm_counts"] = {k: v for k, v in self.counts.minus(before).as_dict().items() if v}
        if shots and self.out_dir is not None and self.vcfg.record:  # paper Figure 4(e), beside the exchanges
            try:
                save_strip(self.out_dir / "vlm" / "images", ctx.step, [shots[i] for i in sorted(shots)], choice.index)
            except OSError as exc:
                log.warning("could not write the frontier strip of decision %d: %s", ctx.step, exc)
        return choice

    def _decide(self, ctx: DecisionContext) -> Choice:
        n = len(ctx.frontiers)
        if n == 0:
            return Choice(index=-1, reason="no_frontier")
        if n == 1 and self.vcfg.skip_forced:
            self.counts.skipped_forced += 1
            return Choice(index=0, reason="forced")
        self.counts.decisions += 1
        choice = Choice(index=-1, reason="vlm")
        if self.session.disabled:
            choice.events.append({"event": "provider_disabled", "message": self.session.disabled})
            return self._fallback(ctx, "provider_disabled", choice)
        map_png, images = prompt_pngs(ctx, self.vcfg, [ctx.capture(i) for i in range(n)])
        parts = decision_parts(self.prompt, map_png, images)
        if not self.vcfg.send_images:  # a text-only model: the same text, every caption included
            parts = [p for p in parts if not isinstance(p, ImagePart)]

        budget = self.vcfg.decision_timeout_s
        res = self.session.ask(parts, ctx.step, "decision", budget_s=budget)
        self._account(choice, res)
        if res.reply is None:
            return self._failed(ctx, res, choice)
        parsed = parse(res.reply.text, n, self.vcfg.parser)
        if parsed.index is None:
            self.counts.unreadable_replies += 1
            choice.events.append({"event": "invalid_reply", "reason": parsed.reason, "reply": res.reply.text[:200]})
            if self.vcfg.corrective_turn:
                choice.events.append({"event": "corrective_turn", "reason": parsed.reason})
                res2 = self.session.ask([TextPart(corrective_text(parsed.reason, n))], ctx.step, "corrective",
                                        budget_s=budget - choice.latency_s)
                self._account(choice, res2)
                if res2.reply is None:
                    return self._failed(ctx, res2, choice)
                parsed = parse(res2.reply.text, n, self.vcfg.parser)
                if parsed.index is not None:
                    choice.index, choice.reason, choice.reasoning = parsed.index, "vlm:corrected", parsed.reasoning
                    self._asked[ctx.step] = "your choice"
                    self.counts.answered += 1
                    self.counts.corrected += 1
                    return choice
                self.counts.unreadable_replies += 1
                choice.events.append({"event": "invalid_reply", "reason": parsed.reason,
                                      "reply": res2.reply.text[:200]})
            if self.vcfg.invalid_reply_rule == "blacklist_all":
                choice.index, choice.reason = -1, "blacklist_all"
                choice.events.append({"event": "blacklist_all", "reason": parsed.reason})
                self._asked[ctx.step] = "blacklist_all"
                self.counts.blacklisted_all += 1
                return choice
            return self._fallback(ctx, "invalid_reply", choice)
        choice.index, choice.reasoning = parsed.index, parsed.reasoning
        self._asked[ctx.step] = "your choice"
        self.counts.answered += 1
        return choice

    def _failed(self, ctx: DecisionContext, res: Any, choice: Choice) -> Choice:
        err = res.error
        detail = redact(str(err), self.provider.secrets())[:200] if err is not None else ""
        return self._fallback(ctx, err.kind if err is not None else "provider", choice, detail)

    # -- after the decision ------------------------------------------------------------------

    def outcome(self, record: DecisionRecord) -> None:
        how = self._asked.pop(record.step, None)
        if how is None or not self.vcfg.report_outcomes:
            return
        if how == "blacklist_all":
            self.session.note("Your previous reply could not be read; all of its frontiers were set aside.")
            return
        result = "reached" if record.outcome == "reached" else f"not reached ({record.outcome or 'unknown'})"
        who = "" if how == "your choice" else f" ({how})"
        self.session.note(f"Previous decision: frontier {record.choice}{who} was {result}.")

    def summary(self) -> dict[str, Any]:
        """Provider, model (the one actually used), replay source and every count
        (:class:`~vlmexplore.vlm.counts.VlmCounts`); ``calls`` and ``unreadable`` are the older names
        of ``requests`` and ``blacklisted_all``."""
        c = self.counts.as_dict()
        return {"provider": self.provider.name, "model": self.provider.model, "replay_of": self.replay_of, **c,
                "calls": c["requests"], "unreadable": c["blacklisted_all"]}

    def close(self) -> None:
        if self.session.log.folder is not None:
            try:
                (self.session.log.folder / "summary.json").write_text(json.dumps(self.summary(), indent=1))
            except OSError:
                pass
        self.session.close()
        self.fallback.close()


def make_selector(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> VlmSelector:
    """Build the selector and check its provider (:func:`vlmexplore.vlm.preflight.check`): a missing
    SDK or key, a bad base URL, an unreachable server, an unknown model, a refused key, a prompt file
    or replay record that cannot be read all fail here, in one line, before the episode starts."""
    sel = VlmSelector(cfg, rng, out_dir)
    try:
        check(cfg.vlm, sel.provider)
    except BaseException:
        sel.close()
        raise
    if sel.provider.model and not cfg.vlm.model and not sel.provider.simulated:
        cfg.vlm.model = sel.provider.model  # the model the server chose, so config.yaml reruns the same one
    return sel


def preflight(cfg: Config) -> None:
    """The check a bench runs once before its episodes (``PREFLIGHTS``, runner/registry.py):
    :func:`vlmexplore.vlm.preflight.check` of ``cfg.vlm`` without building the selector."""
    check(cfg.vlm)


__all__ = ["EmptyReply", "VlmSelector", "make_selector", "preflight"]
