"""What the report keeps apart: episodes are grouped by what changes their behaviour.

An episode's group is its method (the selector for the paper's loop, or the bench's label), its
preset, every config value that differs from that preset's (``variant``: only sections the method
reads; bookkeeping such as recording, timeouts and the server's address left out), and whether its
VLM answers were a replay of a recorded run. Tables, figures and captions show one row, line or
panel per group, so a ``default`` and a ``paper`` run are never averaged together and a replay is
never counted as another seed of the run it replays.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from vlmexplore.core.config import PRESETS, ConfigError, make_config

ALWAYS = ("sim", "frontier", "loop", "nav", "limits")  # sections every method of the loop reads
SECTION_OF = {"vlm": "vlm", "rollout": "rollout", "gain": "gain", "explore_lite": "explore_lite", "nbv": "nbv",
              "tour": "tour"}  # selector or method -> its own section
BOOKKEEPING = frozenset({
    "vlm.record", "vlm.replay_file", "vlm.base_url", "vlm.timeout_s", "vlm.decision_timeout_s",
    "vlm.retry_delay_max_s", "limits.max_wall_time_s", "vlm.check", "vlm.max_reply_bytes", "vlm.stream",
})  # what does not change a decision
REPLAY_BLIND = frozenset({"vlm.provider", "vlm.model"})  # a replay answers as the recording did


@lru_cache(maxsize=4)
def _preset_values(preset: str) -> dict[str, dict[str, Any]]:
    return make_config(preset).to_dict()


def is_replay(result: dict[str, Any]) -> bool:
    """Whether the episode's VLM answers came from a recorded run (no model was asked)."""
    vlm = result.get("vlm")
    if isinstance(vlm, dict) and vlm.get("replay_of"):
        return True
    cfg = result.get("config")
    section = cfg.get("vlm") if isinstance(cfg, dict) else None
    return isinstance(section, dict) and result.get("selector") == "vlm" and section.get("provider") == "replay"


def variant(result: dict[str, Any]) -> str:
    """The config values of the episode that differ from its preset's, as ``key=value`` joined by
    spaces ('' when none, or when result.json holds no config)."""
    cfg = result.get("config")
    if not isinstance(cfg, dict):
        return ""
    preset = str(cfg.get("preset") or result.get("preset") or "default")
    if preset not in PRESETS:
        return ""
    try:
        base = _preset_values(preset)
    except ConfigError:
        return ""
    sections = list(ALWAYS)
    for name in (result.get("selector"), result.get("method")):
        if isinstance(name, str) and name in SECTION_OF and SECTION_OF[name] not in sections:
            sections.append(SECTION_OF[name])
    skip = BOOKKEEPING | (REPLAY_BLIND if is_replay(result) else frozenset())
    out = []
    for section in sections:
        values, defaults = cfg.get(section), base.get(section, {})
        if not isinstance(values, dict):
            continue
        for key in sorted(values):
            name = f"{section}.{key}"
            if name not in skip and key in defaults and values[key] != defaults[key]:
                out.append(f"{name}={values[key]}")
    return " ".join(out)


def group_label(method: str, result: dict[str, Any]) -> str:
    """``nearest (default)``, ``vlm (paper, replay)``, ``nearest (default, loop.final_sweep=False)``;
    ``method`` is the episode's method label (the selector for the paper's loop, the bench's label)."""
    cfg = result.get("config")
    parts = [str(result.get("preset") or (cfg.get("preset") if isinstance(cfg, dict) else "") or "")]
    # a value the method's label already names (a bench contender "vlm:openai:gpt-4o") is not repeated
    parts.append(" ".join(kv for kv in variant(result).split() if kv.split("=", 1)[1] not in method))
    if is_replay(result):
        parts.append("replay")
    extra = ", ".join(p for p in parts if p)
    return f"{method} ({extra})" if extra else method


def base_method(label: str) -> str:
    """The method of a group label (the text before its parenthesis)."""
    return label.split(" (", 1)[0]
