"""Replay: answers from a recorded episode (``<episode>/vlm/exchanges.jsonl``), no network.

Each request must match the recorded one at the same position (the text of the last user turn and
its number of images); otherwise :class:`ReplayDiverged` says where. Recorded faults are raised
again (same kind, same Retry-After) and recorded latencies are returned, so the episode's
simulated time, and so its trajectory, come out the same. Image content may differ across
machines (rendering); a mismatch there is logged, not fatal.
"""

from __future__ import annotations

import logging
from typing import Any

from vlmexplore.core.config import VlmConfig
from vlmexplore.core.errors import UserError
from vlmexplore.vlm.chat import ERROR_TYPES, ImagePart, ProviderError, RateLimited, Reply, Turn
from vlmexplore.vlm.providers.base import ProviderSetupError
from vlmexplore.vlm.record import read_exchanges

log = logging.getLogger(__name__)


class ReplayDiverged(UserError):
    """The run asked something the record did not: the replay cannot go on."""


class ReplayProvider:
    name = "replay"
    simulated = True
    check_request = "none (the record was read)"

    def __init__(self, cfg: VlmConfig) -> None:
        if not cfg.replay_file:
            raise ProviderSetupError("the replay provider needs a recorded episode: set vlm.replay_file")
        try:
            self._ex = [e for e in read_exchanges(cfg.replay_file)]
        except FileNotFoundError:
            raise ProviderSetupError(f"no VLM record (vlm/exchanges.jsonl) at {cfg.replay_file}") from None
        except OSError as exc:
            raise ProviderSetupError(f"cannot read VLM record {cfg.replay_file}: {exc.__class__.__name__}") from None
        self._i = 0
        self.model = str(self._ex[0].get("model", "")) if self._ex else (cfg.model or "")
        self.source = cfg.replay_file
        self.key_vars: tuple[str, ...] = ()
        self.has_key = False
        self._warned = False

    def secrets(self) -> list[str]:
        return []

    def check(self, timeout_s: float) -> list[str]:
        return [self.model] if self.model else []  # the record was read when the provider was built

    @property
    def remaining(self) -> int:
        return len(self._ex) - self._i

    def send(self, history: list[Turn], timeout_s: float) -> Reply:
        if self._i >= len(self._ex):
            raise ReplayDiverged(f"replay: the run made more VLM requests than the record's {len(self._ex)}")
        e: dict[str, Any] = self._ex[self._i]
        self._i += 1
        last = next((t for t in reversed(history) if t.role == "user"), Turn("user"))
        if last.text != e.get("last_user_text", "") or last.n_images != len(e.get("last_user_images", [])):
            raise ReplayDiverged(
                f"replay: request {e.get('seq')} (decision step {e.get('step')}) differs from the record "
                f"({last.n_images} images vs {len(e.get('last_user_images', []))}; text "
                f"{'same' if last.text == e.get('last_user_text') else 'different'})")
        shas = [p.sha256 for p in last.parts if isinstance(p, ImagePart)]
        if shas != e.get("last_user_images") and not self._warned:
            log.warning("replay: images differ from the record (rendering differences); going on")
            self._warned = True
        latency = float(e.get("latency_s") or 0.0)
        err = e.get("error")
        if err:
            cls = ERROR_TYPES.get(str(err.get("kind")), ProviderError)
            if cls is RateLimited:
                raise RateLimited(str(err.get("message", "")), err.get("retry_after"), latency)
            raise cls(str(err.get("message", "")), latency)
        return Reply(str(e.get("reply") or ""), int(e.get("tokens_in") or 0), int(e.get("tokens_out") or 0),
                     latency, str(e.get("model") or self.model), str(e.get("finish") or ""))

    def close(self) -> None:
        pass
