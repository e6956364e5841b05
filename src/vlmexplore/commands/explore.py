"""``vlmexplore explore``: one episode on a world, with progress and a one-line summary.

Progress is a bar when stderr is a terminal, else a line every few seconds (``--quiet``: none).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vlmexplore.commands.args import (
    add_config_args,
    add_vlm_args,
    config_overrides,
    given_vlm_flags,
    unused_vlm_flags,
)
from vlmexplore.core.errors import UserError
from vlmexplore.runner.outdir import check_out_dir, removed_on_user_error
from vlmexplore.runner.registry import METHODS, SELECTORS
from vlmexplore.runner.terminations import ERROR, INTERRUPTED, VLM_ERROR
from vlmexplore.util import signals


def add_episode_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", default="office",
                   help="catalogue name ('vlmexplore worlds list'), generated:STYLE[:SEED[:WxH]] (a generated "
                   "building, e.g. generated:office:7:25x18), or a map file (.yaml map_server, .json HouseExpo)")
    p.add_argument("--method", default="frontier", choices=sorted(METHODS),
                   help="exploration method (frontier = the paper's loop, which takes --selector)")
    p.add_argument("--selector", default=None, choices=sorted(SELECTORS),
                   help="how the paper's loop picks the next frontier (--method frontier only; default: nearest)")
    p.add_argument("--start", type=str, default=None, metavar="X,Y[,YAW]",
                   help="start pose in the world frame, metres and radians (default: the world's start, "
                   "as 'vlmexplore worlds show' prints it; see --random-start)")
    add_config_args(p, seed_help="seed of the episode's random draws (and of the start pose with --random-start)")
    add_vlm_args(p)


def chosen_selector(method: str, selector: str | None, args: argparse.Namespace) -> str:
    """The selector of an episode: ``--selector`` only goes with the paper's loop, and the
    ``--vlm-*`` flags only with ``--selector vlm``; either mistake is one line, before anything runs
    (else the run would quietly be another one than the user asked for)."""
    if selector is not None and method != "frontier":
        raise UserError(f"--selector {selector} is for the paper's loop (--method frontier); "
                        f"--method {method} chooses its own goals: drop --selector")
    chosen = selector or "nearest"
    given = given_vlm_flags(args)
    if given and method != "frontier":
        raise UserError(unused_vlm_flags(given, "--selector vlm", f"--method {method} asks no VLM", "drop them"))
    if given and chosen != "vlm":
        raise UserError(unused_vlm_flags(given, "--selector vlm", f"this run uses --selector {chosen}",
                                         "add --selector vlm or drop them"))
    return chosen


def cmd_explore(args: argparse.Namespace) -> int:
    from vlmexplore.runner.episode import EpisodeSpec, default_run_dir, run_episode, summary_line
    from vlmexplore.worlds.start import parse_start

    args.selector = chosen_selector(args.method, args.selector, args)
    spec = EpisodeSpec(
        world=args.world, method=args.method, selector=args.selector, preset=args.preset, seed=args.seed,
        start=parse_start(args.start) if args.start else None, random_start=args.random_start,
        config_file=args.config_file,
        overrides=config_overrides(args), max_distance=args.max_distance,
    )
    out = Path(args.out) if args.out else default_run_dir(args.world, args.method, args.selector, args.seed)
    check_out_dir(out, flag="--out", force=args.force, kind="episode")
    with removed_on_user_error(out):  # a mistake found once the folder was made leaves none behind
        result = run_episode(spec, out, progress=not args.quiet, replace=args.force)
    print(summary_line(result) + f" -> {out}")
    termination = result["termination"]
    if termination in (ERROR, VLM_ERROR):
        what = "error during the episode" if termination == ERROR else "the VLM failed"
        print(f"vlmexplore: {what}: {result['error']} (partial results in {out})", file=sys.stderr)
        return 1
    return signals.exit_status() if termination == INTERRUPTED else 0  # 130 for Ctrl-C, 143 for SIGTERM


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "explore", help="explore a world with the paper's loop or a baseline",
        description="Run one episode on a world and write its folder (result.json, trajectory.csv, map.png, ...). "
        "The robot starts at the world's start, the pose 'vlmexplore worlds show WORLD' prints, unless --start "
        "gives one or --random-start lets --seed choose one.")
    add_episode_args(p)
    p.add_argument("--out", default=None, help="episode folder (default: a new folder under runs/)")
    p.add_argument("--force", action="store_true",
                   help="write into an --out folder that already holds an episode or other files (the files "
                   "an earlier episode wrote there are removed first; other files are kept)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or progress lines")
    p.set_defaults(func=cmd_explore)
