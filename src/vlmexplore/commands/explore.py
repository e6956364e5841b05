"""``vlmexplore explore``: one episode on a world, with a progress bar and a one-line summary."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from vlmexplore.core.errors import UserError
from vlmexplore.runner.registry import METHODS, SELECTORS


def parse_start(text: str) -> tuple[float, float, float]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (2, 3):
        raise UserError(f"--start expects X,Y or X,Y,YAW (metres, radians), got {text!r}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UserError(f"--start expects numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise UserError(f"--start expects finite numbers, got {text!r}")
    if len(vals) == 2:
        vals.append(0.0)
    return vals[0], vals[1], vals[2]


def add_episode_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", default="office", help="catalogue name or map file (.yaml map_server, .json HouseExpo)")
    p.add_argument("--method", default="frontier", choices=sorted(METHODS),
                   help="exploration method (frontier = the paper's loop, which takes --selector)")
    p.add_argument("--selector", default="nearest", choices=sorted(SELECTORS), help="frontier selector")
    p.add_argument("--preset", default="default", choices=["default", "paper"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--start", type=str, default=None, help="start pose X,Y[,YAW] in the world frame")
    p.add_argument("--config", dest="config_file", default=None, help="YAML file of config sections")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set frontier.max_distance_m=4 (repeatable)")
    p.add_argument("--max-distance", type=float, default=None, help="stop after this many metres")
    p.add_argument("--vlm-provider", default=None, help="gemini, openai, anthropic or replay")
    p.add_argument("--vlm-model", default=None)
    p.add_argument("--vlm-base-url", default=None, help="e.g. http://localhost:8000/v1 for vLLM / Ollama")
    p.add_argument("--vlm-replay", default=None, help="episode folder (or exchanges file) to replay")


def vlm_overrides(args: argparse.Namespace) -> list[str]:
    out = []
    if args.vlm_provider:
        out.append(f"vlm.provider={args.vlm_provider}")
    if args.vlm_model:
        out.append(f"vlm.model={args.vlm_model}")
    if args.vlm_base_url:
        out.append(f"vlm.base_url={args.vlm_base_url}")
    if args.vlm_replay:
        out.append(f"vlm.replay_file={args.vlm_replay}")
        if not args.vlm_provider:
            out.append("vlm.provider=replay")
    return out


def _default_out(world: str, method: str, selector: str, seed: int) -> Path:
    from vlmexplore.runner.episode import new_run_dir

    stem = Path(world).stem if ("/" in world or world.endswith((".yaml", ".yml", ".json"))) else world
    stem = stem.replace(":", "_")
    name = method if method != "frontier" else selector
    return new_run_dir(f"{stem}-{name}-s{seed}")


def cmd_explore(args: argparse.Namespace) -> int:
    from vlmexplore.runner.episode import EpisodeSpec, run_episode, summary_line

    spec = EpisodeSpec(
        world=args.world, method=args.method, selector=args.selector, preset=args.preset, seed=args.seed,
        start=parse_start(args.start) if args.start else None, config_file=args.config_file,
        overrides=list(args.overrides) + vlm_overrides(args), max_distance=args.max_distance,
    )
    out = Path(args.out) if args.out else _default_out(args.world, args.method, args.selector, args.seed)
    if out.exists() and (out / "result.json").exists() and not args.force:
        raise UserError(f"{out} already holds an episode (result.json); choose another --out or pass --force")
    result = run_episode(spec, out, progress=not args.quiet and sys.stderr.isatty())
    print(summary_line(result) + f" -> {out}")
    if result["termination"] == "error":
        print(f"vlmexplore: error during the episode: {result['error']} (partial results in {out})", file=sys.stderr)
        return 1
    return 130 if result["termination"] == "interrupted" else 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("explore", help="explore a world with the paper's loop or a baseline")
    add_episode_args(p)
    p.add_argument("--out", default=None, help="episode folder (default: a new folder under runs/)")
    p.add_argument("--force", action="store_true", help="overwrite an existing episode folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_explore)
