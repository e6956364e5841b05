"""Argument groups shared by the commands that run episodes (``explore``, ``bench``, ``ros``).

- :func:`add_config_args`: ``--preset`` (from :data:`vlmexplore.core.config.PRESETS`), ``--config``,
  ``--set`` (repeatable), ``--seed`` and ``--max-distance``;
- :func:`add_vlm_args`: the ``--vlm-*`` flags, turned into ``vlm.*`` config overrides by
  :func:`vlm_overrides`.

Each command adds a group once, so a flag means the same everywhere and is documented once.
"""

from __future__ import annotations

import argparse

from vlmexplore.core.config import PRESETS
from vlmexplore.vlm.providers import provider_help

RANDOM_START_HELP = ("start at a random safe pose chosen by --seed instead of the world's start "
                     "(the one 'vlmexplore worlds show' prints)")


def add_config_args(p: argparse.ArgumentParser, seed_help: str | None = "random seed of the episode",
                    max_distance: bool = True, random_start_help: str | None = RANDOM_START_HELP) -> None:
    """``--preset``, ``--config``, ``--set``, ``--seed`` (unless ``seed_help`` is None),
    ``--random-start`` (unless ``random_start_help`` is None) and ``--max-distance`` (unless
    ``max_distance`` is False)."""
    g = p.add_argument_group("configuration (docs/PARAMETERS.md lists every key)")
    g.add_argument("--preset", default="default", choices=list(PRESETS),
                   help="parameter preset: the package's defaults, or the paper's settings")
    g.add_argument("--config", dest="config_file", default=None, metavar="FILE",
                   help="YAML file of config sections, applied after the preset")
    g.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set frontier.max_distance_m=4 (repeatable)")
    if seed_help is not None:
        g.add_argument("--seed", type=int, default=0, help=seed_help)
    if random_start_help is not None:
        g.add_argument("--random-start", action="store_true", help=random_start_help)
    if max_distance:
        g.add_argument("--max-distance", type=float, default=None, metavar="M",
                       help="stop after driving this many metres (sets limits.max_distance_m)")


def add_vlm_args(p: argparse.ArgumentParser, used_with: str = "--selector vlm") -> argparse._ArgumentGroup:
    """The ``--vlm-*`` flags (for ``--selector vlm``, or what ``used_with`` says); returns the group
    so a command may add to it."""
    g = p.add_argument_group(f"VLM (only with {used_with}; docs/vlm.md)")
    g.add_argument("--vlm-provider", default=None, help=provider_help("vlm.provider"))
    g.add_argument("--vlm-model", default=None, help="model name (vlm.model; default: the provider's)")
    g.add_argument("--vlm-base-url", default=None,
                   help="server URL, e.g. http://localhost:8000/v1 for vLLM / Ollama (vlm.base_url)")
    g.add_argument("--vlm-replay", default=None, metavar="FOLDER",
                   help="replay the VLM answers recorded in this episode folder (or exchanges file)")
    g.add_argument("--vlm-on-error", default=None, choices=["fallback", "stop"],
                   help="when the VLM fails a decision for good: use the fallback selector, or stop the "
                   "episode with termination vlm_error (vlm.on_error; default: the preset's, "
                   "fallback in default, stop in paper)")
    g.add_argument("--vlm-check", default=None, choices=["auto", "models", "vision", "off"],
                   help="the check before the run (vlm.check): the server, key and model; also that the model "
                   "reads an image; none; auto (the default): vision with --vlm-base-url, else models")
    return g


VLM_FLAGS = ("vlm_provider", "vlm_model", "vlm_base_url", "vlm_replay", "vlm_on_error", "vlm_check")


def given_vlm_flags(args: argparse.Namespace) -> list[str]:
    """The ``--vlm-*`` flags given on the command line (each is None unless given)."""
    return ["--" + name.replace("_", "-") for name in VLM_FLAGS if getattr(args, name, None) not in (None, "", [])]


def unused_vlm_flags(given: list[str], needs: str, uses: str, fix: str) -> str:
    """The one-line error for ``--vlm-*`` flags given to a run without a VLM: ``given`` (the flags),
    ``needs`` (what they go with), ``uses`` (what the run uses instead), ``fix`` (the way out)."""
    verb = "applies" if len(given) == 1 else "apply"
    return f"{', '.join(given)} only {verb} with {needs}, and {uses}: {fix}"


def vlm_overrides(args: argparse.Namespace) -> list[str]:
    """The ``vlm.*`` config overrides the ``--vlm-*`` flags stand for (they apply after ``--set``)."""
    out = []
    if getattr(args, "vlm_provider", None):
        out.append(f"vlm.provider={args.vlm_provider}")
    if getattr(args, "vlm_model", None):
        out.append(f"vlm.model={args.vlm_model}")
    if getattr(args, "vlm_base_url", None):
        out.append(f"vlm.base_url={args.vlm_base_url}")
    if getattr(args, "vlm_on_error", None):
        out.append(f"vlm.on_error={args.vlm_on_error}")
    if getattr(args, "vlm_check", None):
        out.append(f"vlm.check={args.vlm_check}")
    if getattr(args, "vlm_replay", None):
        out.append(f"vlm.replay_file={args.vlm_replay}")
        if not getattr(args, "vlm_provider", None):
            out.append("vlm.provider=replay")
    return out


def config_overrides(args: argparse.Namespace) -> list[str]:
    """``--set`` values followed by the ``--vlm-*`` flags' overrides."""
    return list(getattr(args, "overrides", []) or []) + vlm_overrides(args)
