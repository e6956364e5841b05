"""``vlmexplore decisions make`` and ``vlmexplore decisions score``: the offline decision benchmark."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vlmexplore.commands.args import given_vlm_flags, unused_vlm_flags
from vlmexplore.core.errors import UserError
from vlmexplore.vlm.providers import provider_help


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "decisions", help="the offline decision benchmark: make a set of decisions, score any selector on it",
        description="Decision points of rollout episodes, with each candidate's continuation distance, scored "
        "in metres of regret for any selector or VLM.")
    sub = p.add_subparsers(dest="decisions_command", metavar="ACTION")
    m = sub.add_parser("make", help="run rollout episodes and write a decision set",
                       description="Run the paper's loop with the privileged rollout reference on each world and "
                       "seed, keep every decision point exactly as a VLM would be asked it, and write a versioned set.")
    m.add_argument("--worlds", default="office,apartment", help="comma-separated worlds (catalogue names, files or sets)")
    m.add_argument("--seeds", default="1", help="N (seeds 0..N-1) or a comma-separated list")
    m.add_argument("--out", required=True, help="folder of the new set")
    m.add_argument("--preset", default="default", choices=("default", "paper"), help="config preset of the episodes")
    m.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every episode (repeatable)")
    m.add_argument("--image-format", default="png", choices=("png", "jpeg"),
                   help="frontier images as the PNG bytes a VLM is sent, or JPEG (smaller sets)")
    m.add_argument("--random-start", action="store_true",
                   help="each seed chooses its own start (seeded) instead of the world's start")
    m.add_argument("--force", action="store_true", help="replace --out if it exists")
    m.set_defaults(func=cmd_make)

    s = sub.add_parser("score", help="score selectors or VLMs on a decision set",
                       description="Put every decision of SET to each contender, one chat per episode in order as "
                       "in a run, and write per-decision rows and a summary of the regret in metres. Off-policy: "
                       "the chat is told what the recorded robot did, which may differ from the contender's choice.")
    s.add_argument("set", nargs="?", default=None, help="decision set folder (default: the built-in set)")
    s.add_argument("--selector", action="append", default=[],
                   help="selector(s) to score, comma-separated or repeated: nearest, random, gain, vlm")
    s.add_argument("--vlm-provider", default=None, help=provider_help())
    s.add_argument("--vlm-model", action="append", default=[], help="model name; repeat to compare several models")
    s.add_argument("--vlm-base-url", default=None, help="e.g. http://localhost:8000/v1 for vLLM / Ollama")
    s.add_argument("--vlm-replay", default=None, help="a previous score output folder of a VLM contender to replay")
    s.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every contender (repeatable)")
    s.add_argument("--fresh-chat", action="store_true", help="a new chat for every decision instead of one per episode")
    s.add_argument("--seed", type=int, default=0, help="seed of the random selector")
    s.add_argument("--out", default=None, help="output folder (reused to resume; default: runs/decisions-score)")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    s.set_defaults(func=cmd_score)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _seeds(text: str) -> list[int]:
    try:
        if "," in text:
            return [int(x) for x in text.split(",") if x.strip()]
        n = int(text)
    except ValueError:
        raise UserError(f"--seeds expects N or a comma-separated list of integers, got {text!r}") from None
    if n < 1 or n > 1000:
        raise UserError(f"--seeds N must be between 1 and 1000, got {n}")
    return list(range(n))


def _worlds(text: str) -> list[str]:
    from vlmexplore.worlds.catalogue import expand_world_set, load_world

    out: list[str] = []
    for w in [x.strip() for x in text.split(",") if x.strip()]:
        out.extend(expand_world_set(w))
    for w in out:
        load_world(w)  # a mistake is one line before anything runs
    return out


def cmd_make(args: argparse.Namespace) -> int:
    from vlmexplore.decisions.make import make_set

    header = make_set(_worlds(args.worlds), _seeds(args.seeds), Path(args.out), args.preset, args.overrides,
                      "jpeg" if args.image_format == "jpeg" else "png", args.force, random_start=args.random_start)
    print(f"decision set: {header['decisions']} decisions from {len(header['episodes'])} episodes -> {args.out}")
    return 0


def contenders_from(args: argparse.Namespace) -> list:  # type: ignore[type-arg]
    from vlmexplore.decisions.score import Contender
    from vlmexplore.runner.registry import SELECTORS

    names = [n.strip() for item in (args.selector or ["nearest,random"]) for n in item.split(",") if n.strip()]
    given = given_vlm_flags(args)
    if given and "vlm" not in names:
        raise UserError(unused_vlm_flags(given, "--selector vlm", f"this scores {', '.join(names)}",
                                         "add vlm to --selector or drop them"))
    out = []
    base = list(args.overrides)
    for name in names:
        if name not in SELECTORS:
            import difflib

            near = difflib.get_close_matches(name, list(SELECTORS), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise UserError(f"unknown selector {name!r}{hint} (choose from {', '.join(sorted(SELECTORS))})")
        if name != "vlm":
            out.append(Contender(label=name, selector=name, overrides=base))
            continue
        vlm = list(base)
        if args.vlm_provider:
            vlm.append(f"vlm.provider={args.vlm_provider}")
        if args.vlm_base_url:
            vlm.append(f"vlm.base_url={args.vlm_base_url}")
        if args.vlm_replay:
            out.append(Contender(label=f"vlm-replay:{Path(args.vlm_replay).name}", selector="vlm", overrides=vlm,
                                 replay_dir=args.vlm_replay))
            continue
        models = args.vlm_model or [""]
        for model in models:
            label = f"vlm:{args.vlm_provider or 'default'}:{model or 'default'}".replace("/", "_")
            out.append(Contender(label=label, selector="vlm", overrides=vlm + ([f"vlm.model={model}"] if model else [])))
    return out


def check_providers(path: Path, contenders: list) -> None:  # type: ignore[type-arg]
    """Every VLM contender's provider, checked before the first decision is scored
    (:func:`vlmexplore.vlm.preflight.check`: an unreachable server, an unknown model or a refused
    key is one line naming the flag); a replay's record is read when its episodes are."""
    from vlmexplore.core.config import config_from_dict, set_value
    from vlmexplore.decisions.fmt import read_set
    from vlmexplore.vlm.preflight import check

    vlm = [c for c in contenders if c.selector == "vlm" and not c.replay_dir]
    if not vlm:
        return
    header = read_set(path).header
    for c in vlm:
        cfg = config_from_dict(header.get("config") or {})
        cfg.vlm.replay_file = ""
        for item in c.overrides:
            key, _, value = item.partition("=")
            set_value(cfg, key.strip(), value.strip())
        check(cfg.vlm)


def cmd_score(args: argparse.Namespace) -> int:
    from vlmexplore.decisions.fmt import builtin_set
    from vlmexplore.decisions.score import OFF_POLICY, score_set, table

    path = Path(args.set) if args.set else builtin_set()
    contenders = contenders_from(args)
    check_providers(path, contenders)
    out = Path(args.out) if args.out else Path("runs") / "decisions-score"
    summary = score_set(path, contenders, out, fresh_chat=args.fresh_chat, seed=args.seed, progress=not args.quiet)
    print(table(summary["contenders"] + summary["references"]))
    print(f"{summary['decisions']} decisions from {summary['episodes']} episodes of {path}; {summary['chat']}.")
    print(OFF_POLICY + ".")
    print(f"-> {out}", file=sys.stderr)
    return 0
