"""``vlmexplore decisions make`` and ``vlmexplore decisions score``: the offline decision benchmark."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any

from vlmexplore.commands.args import given_vlm_flags, unused_vlm_flags
from vlmexplore.core.errors import UserError
from vlmexplore.util import signals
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
    m.add_argument("--worlds", default=None, help="comma-separated worlds (catalogue names, files or sets)")
    m.add_argument("--seeds", default=None, help="N (seeds 0..N-1) or a comma-separated list")
    m.add_argument("--out", required=True, help="folder of the new set")
    m.add_argument("--preset", default="default", choices=("default", "paper"), help="config preset of the episodes")
    m.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every episode (repeatable)")
    m.add_argument("--image-format", default="png", choices=("png", "jpeg"),
                   help="frontier images as the PNG bytes a VLM is sent, or JPEG (smaller sets)")
    m.add_argument("--random-start", action="store_true",
                   help="each seed chooses its own start (seeded) instead of the world's start")
    m.add_argument("--standard", action="store_true",
                   help="the standard set's episodes (33 worlds x 2 random starts, default preset); "
                   "--worlds, --seeds, --preset, --set and --random-start must then be left out")
    m.add_argument("--workers", type=int, default=1, help="episodes run in parallel (processes)")
    m.add_argument("--force", action="store_true",
                   help="write into a non-empty --out, replacing only the files a set is made of")
    m.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    m.set_defaults(func=cmd_make)

    s = sub.add_parser("score", help="score selectors or VLMs on a decision set",
                       description="Put every decision of SET to each contender, each in a fresh chat with its "
                       "candidates shuffled, and write per-decision rows and a summary of the regret in metres "
                       "with bootstrap intervals and the paired difference to nearest. Off-policy: every "
                       "decision comes from the recorded episode.")
    s.add_argument("set", nargs="?", default=None, help="decision set folder (default: the standard set)")
    s.add_argument("--selector", action="append", default=[],
                   help="selector(s) to score, comma-separated or repeated: nearest, random, gain, vlm")
    s.add_argument("--vlm-provider", default=None, help=provider_help())
    s.add_argument("--vlm-model", action="append", default=[], help="model name; repeat to compare several models")
    s.add_argument("--vlm-base-url", default=None, help="e.g. http://localhost:8000/v1 for vLLM / Ollama")
    s.add_argument("--vlm-replay", default=None, help="a previous score output folder of a VLM contender to replay")
    s.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every contender (repeatable)")
    s.add_argument("--chat", default="fresh", choices=("fresh", "episode"),
                   help="fresh: a new chat for every decision (default); episode: one chat per episode, in order, "
                   "told nothing of what happened after each answer")
    s.add_argument("--seed", type=int, default=0, help="seed of the random selector and of the bootstrap")
    s.add_argument("--shuffle-seed", type=int, default=0,
                   help="seed of the candidates' shuffled numbering (the same for every contender)")
    s.add_argument("--sample", type=int, default=0, metavar="N",
                   help="put only N of the scored decisions (drawn by --seed) to each contender: a quick look")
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

    if args.standard:
        from vlmexplore.decisions import standard

        given = [f for f, v in (("--worlds", args.worlds), ("--seeds", args.seeds), ("--set", args.overrides),
                                ("--random-start", args.random_start), ("--preset", args.preset != "default")) if v]
        if given:
            raise UserError(f"--standard fixes the episodes; leave out {', '.join(given)}")
        worlds, seeds, preset, random_start = standard.WORLDS, standard.SEEDS, standard.PRESET, standard.RANDOM_START
        command = standard.COMMAND
    else:
        worlds, seeds = _worlds(args.worlds or "office,apartment"), _seeds(args.seeds or "1")
        preset, random_start = args.preset, args.random_start
        command = "vlmexplore decisions make " + " ".join(shlex.quote(a) for a in sys.argv[3:]) if len(sys.argv) > 3 else ""
    try:
        header = make_set(worlds, seeds, Path(args.out), preset, args.overrides,
                          "jpeg" if args.image_format == "jpeg" else "png", args.force, progress=not args.quiet,
                          random_start=random_start, workers=args.workers, command=command)
    except KeyboardInterrupt:
        how = f" ({signals.received_name()})" if signals.received_name() else ""
        print(f"decisions make: interrupted{how}; a set is written whole at its end, so none was written to "
              f"{args.out}; run the same command with --force to start again", file=sys.stderr)
        return signals.exit_status()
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
            out.append(Contender(label=f"vlm-replay-{Path(args.vlm_replay).name}", selector="vlm", overrides=vlm,
                                 replay_dir=args.vlm_replay))
            continue
        models = args.vlm_model or [""]
        for model in models:
            label = f"vlm-{args.vlm_provider or 'default'}-{model or 'default'}".replace("/", "_")
            out.append(Contender(label=label, selector="vlm", overrides=vlm + ([f"vlm.model={model}"] if model else [])))
    return out


def check_providers(ds: Any, contenders: list) -> None:  # type: ignore[type-arg]
    """Every VLM contender's provider, checked before the first decision is scored
    (:func:`vlmexplore.vlm.preflight.check`: an unreachable server, an unknown model or a refused
    key is one line naming the flag); a replay's record is read when its episodes are. The config
    is the user's (the set's preset by name, then the flags): nothing of the set's config is used."""
    from vlmexplore.decisions.score import scoring_config
    from vlmexplore.vlm.preflight import check

    vlm = [c for c in contenders if c.selector == "vlm" and not c.replay_dir]
    for c in vlm:
        check(scoring_config(ds, c).vlm)


def cmd_score(args: argparse.Namespace) -> int:
    from vlmexplore.decisions.fmt import builtin_set, read_set
    from vlmexplore.decisions.score import NOTE, score_set, stale_note, table
    from vlmexplore.runner.outdir import check_out_dir

    path = Path(args.set) if args.set else builtin_set()
    contenders = contenders_from(args)
    ds = read_set(path)  # a broken set is one line before anything is written
    stale = stale_note(ds)
    out = Path(args.out) if args.out else Path("runs") / "decisions-score"
    check_out_dir(out, force=True)
    check_providers(ds, contenders)
    try:
        summary = score_set(ds, contenders, out, chat=args.chat, seed=args.seed, shuffle_seed=args.shuffle_seed,
                            progress=not args.quiet, sample=args.sample)
    except KeyboardInterrupt:
        how = f" ({signals.received_name()})" if signals.received_name() else ""
        print(f"decisions score: interrupted{how}; every decision scored so far is kept in {out}; run the same "
              "command again to resume (scored decisions are not asked again)", file=sys.stderr)
        return signals.exit_status()
    print(table(summary["contenders"] + summary["references"]))
    print(f"{summary['scored']}, from {summary['episodes']} episodes of {path}; "
          f"{'a fresh chat per decision' if args.chat == 'fresh' else 'one chat per episode'}.")
    print(NOTE + ".")
    if stale:
        print(stale + ".")
    print(f"-> {out}", file=sys.stderr)
    return 0
