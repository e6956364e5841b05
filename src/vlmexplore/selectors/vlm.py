"""The ``vlm`` selector: a VLM picks the frontier (paper Section III-C).

At a decision point: render the annotated map, capture one image facing each frontier
(``ctx.capture(i)`` turns the robot), send text + map + frontier images in the paper's order in
the episode's one chat, read the number off the reply.

An unreadable or out-of-range reply (or an empty one):

- ``vlm.invalid_reply_rule = "fallback"`` (ours): one corrective turn in the same chat if
  ``vlm.corrective_turn``, then the fallback selector (``nearest``) for this decision;
- ``vlm.invalid_reply_rule = "blacklist_all"`` (the paper's code, preset ``paper``): the choice is
  ``Choice(index=-1, reason="blacklist_all")``: **the explorer must blacklist every candidate
  of this decision** and go on (the paper's code does exactly that).

A provider that fails (timeouts, 5xx, 429 after the retries; a refusal; a refused key) gives the
fallback's choice for this decision, ``fallback=True``. Every fault, retry, corrective turn and
fallback is in ``Choice.events``. ``Choice.latency_s`` is what the robot must wait (the calls and
the backoff delays), ``tokens_in``/``tokens_out``/``calls`` what it cost.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord, Selector
from vlmexplore.draw.annotate import prompt_map
from vlmexplore.draw.strip import save_strip
from vlmexplore.vlm.chat import EmptyReply, TextPart
from vlmexplore.vlm.parse import parse_reply
from vlmexplore.vlm.prompt import corrective_text, decision_parts, load_prompt, to_png
from vlmexplore.vlm.providers import Provider, make_provider
from vlmexplore.vlm.providers.base import ProviderSetupError
from vlmexplore.vlm.session import ChatSession

log = logging.getLogger(__name__)


class _PathNearest:
    """Fallback used when no geometric selector can be loaded: the shortest path, else index 0."""

    name = "nearest"

    def choose(self, ctx: DecisionContext) -> Choice:
        d = ctx.path_distances()
        finite = [(v, i) for i, v in enumerate(d) if math.isfinite(v)]
        return Choice(index=min(finite)[1] if finite else 0, reason="nearest")

    def outcome(self, record: DecisionRecord) -> None:
        pass

    def close(self) -> None:
        pass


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
    except ImportError:
        if name != "nearest":
            raise ProviderSetupError(f"vlm.fallback selector {name!r} is not available") from None
        return _PathNearest()


class VlmSelector:
    name = "vlm"

    def __init__(self, cfg: Config, rng: np.random.Generator, out_dir: Path | None = None,
                 provider: Provider | None = None) -> None:
        self.cfg = cfg
        self.vcfg = cfg.vlm
        if self.vcfg.invalid_reply_rule not in ("fallback", "blacklist_all"):
            raise ProviderSetupError(
                f"vlm.invalid_reply_rule must be 'fallback' or 'blacklist_all', got {self.vcfg.invalid_reply_rule!r}")
        self.prompt = load_prompt(self.vcfg.prompt_file)
        self.fallback = _make_fallback(cfg, rng)
        self.provider = provider if provider is not None else make_provider(self.vcfg)
        self.out_dir = out_dir
        record_dir = out_dir / "vlm" if (out_dir is not None and self.vcfg.record) else None
        self.session = ChatSession(self.provider, self.vcfg, record_dir)
        self.decisions = 0
        self.fallbacks = 0
        self.skipped_forced = 0
        self._asked: dict[int, str] = {}  # step -> how the choice was made (for outcome notes)

    # -- the decision -------------------------------------------------------------------------

    def _fallback(self, ctx: DecisionContext, cause: str, base: Choice) -> Choice:
        fb = self.fallback.choose(ctx)
        self.fallbacks += 1
        base.events.append({"event": "fallback", "cause": cause, "selector": self.fallback.name, "index": fb.index})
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

        choice = self._decide(replace(ctx, capture=capture))
        if shots and self.out_dir is not None and self.vcfg.record:  # paper Figure 4(e), beside the exchanges
            try:
                save_strip(self.out_dir / "vlm" / "images", ctx.step, [shots[i] for i in sorted(shots)], choice.index)
            except OSError as exc:
                log.warning("could not write the frontier strip of decision %d: %s", ctx.step, exc)
        return choice

    def _decide(self, ctx: DecisionContext) -> Choice:
        n = len(ctx.frontiers)
        self.decisions += 1
        if n == 0:
            return Choice(index=-1, reason="no_frontier")
        if n == 1 and self.vcfg.skip_forced:
            self.skipped_forced += 1
            return Choice(index=0, reason="forced")
        choice = Choice(index=-1, reason="vlm")
        if self.session.disabled:
            choice.events.append({"event": "provider_disabled", "message": self.session.disabled})
            return self._fallback(ctx, "provider_disabled", choice)
        map_rgb = prompt_map(ctx, self.vcfg)
        map_png = to_png(map_rgb, self.vcfg.map_image_px if self.vcfg.map_scale == "fit" else None)
        images = [to_png(ctx.capture(i), self.vcfg.frontier_image_px) for i in range(n)]
        parts = decision_parts(self.prompt, map_png, images)

        res = self.session.ask(parts, ctx.step, "decision")
        self._account(choice, res)
        if res.reply is None:
            return self._fallback(ctx, res.error.kind if res.error else "provider", choice)
        parsed = parse_reply(res.reply.text, n)
        if parsed.index is None:
            choice.events.append({"event": "invalid_reply", "reason": parsed.reason, "reply": res.reply.text[:200]})
            if self.vcfg.corrective_turn:
                choice.events.append({"event": "corrective_turn", "reason": parsed.reason})
                res2 = self.session.ask([TextPart(corrective_text(parsed.reason, n))], ctx.step, "corrective")
                self._account(choice, res2)
                if res2.reply is None:
                    return self._fallback(ctx, res2.error.kind if res2.error else "provider", choice)
                parsed = parse_reply(res2.reply.text, n)
                if parsed.index is not None:
                    choice.index, choice.reason, choice.reasoning = parsed.index, "vlm:corrected", parsed.reasoning
                    self._asked[ctx.step] = "your choice"
                    return choice
                choice.events.append({"event": "invalid_reply", "reason": parsed.reason,
                                      "reply": res2.reply.text[:200]})
            if self.vcfg.invalid_reply_rule == "blacklist_all":
                choice.index, choice.reason = -1, "blacklist_all"
                choice.events.append({"event": "blacklist_all", "reason": parsed.reason})
                self._asked[ctx.step] = "blacklist_all"
                return choice
            return self._fallback(ctx, "invalid_reply", choice)
        choice.index, choice.reasoning = parsed.index, parsed.reasoning
        self._asked[ctx.step] = "your choice"
        return choice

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
        t = self.session.totals
        return {"provider": self.provider.name, "model": self.provider.model, "decisions": self.decisions,
                "calls": t["calls"], "wait_s": round(t["latency_s"], 3), "tokens_in": t["tokens_in"],
                "tokens_out": t["tokens_out"], "fallbacks": self.fallbacks, "failed_requests": t["failures"],
                "skipped_forced": self.skipped_forced}

    def close(self) -> None:
        if self.session.log.folder is not None:
            try:
                (self.session.log.folder / "summary.json").write_text(json.dumps(self.summary(), indent=1))
            except OSError:
                pass
        self.session.close()
        self.fallback.close()


def make_selector(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> VlmSelector:
    """Build the selector; a missing SDK, key, prompt file or replay record fails here, in one line."""
    return VlmSelector(cfg, rng, out_dir)


__all__ = ["EmptyReply", "VlmSelector", "make_selector"]
