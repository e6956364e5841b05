"""``vlmexplore bench`` and ``vlmexplore report``."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from vlmexplore.commands.args import (
    add_config_args,
    add_vlm_args,
    config_overrides,
    given_vlm_flags,
    unused_vlm_flags,
)
from vlmexplore.core.errors import UserError
from vlmexplore.util import signals
from vlmexplore.util.text import shorten

if TYPE_CHECKING:
    from vlmexplore.eval.bench import BenchPlan


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    b = subparsers.add_parser(
        "bench",
        help="run worlds x methods x seeds (resumable), then write the report",
        description="Run every world x method x seed into its own folder under --out, in parallel; "
        "run again with the same --out to resume (finished episodes are skipped). Then writes "
        "results.csv, table.md, figures/ and report.html.",
    )
    b.add_argument("--worlds", required=True, help="comma-separated world names or files, a folder of *.yaml / *.json, or a set: real, generated, catalogue")
    b.add_argument("--methods", default="nearest",
                   help="comma-separated: a selector (nearest, gain, random, vlm) runs the paper's loop with it; "
                   "a method (explore_lite, nbv, tour) runs that method (default: nearest)")
    b.add_argument("--seeds", default="3", help="N (seeds 0..N-1) or a comma-separated list (default 3)")
    b.add_argument("--workers", type=int, default=None, help=f"parallel episodes (default: cores, {os.cpu_count()})")
    b.add_argument("--out", required=True, help="output folder (reused to resume)")
    b.add_argument("--force", action="store_true",
                   help="write into a folder that is not empty and holds no episodes or report")
    add_config_args(b, seed_help=None,  # every episode; --seeds chooses the seeds
                    random_start_help="start each seed's episodes at a random safe pose chosen by the seed "
                    "(default: every episode starts at the world's start)")
    add_vlm_args(b, used_with="--methods vlm")
    b.add_argument("--executor", default="local", choices=("local", "ray"),
                   help="run the episodes in local processes, or on a Ray cluster")
    b.add_argument("--ray-address", default=None, help="Ray cluster address (default: $RAY_ADDRESS, else a local Ray)")
    b.add_argument("--retry-failed", action="store_true", help="run failed episodes again")
    b.add_argument("--no-report", action="store_true", help="skip results/table/plots/report")
    b.add_argument("--paired-to", default=None, metavar="METHOD",
                   help="also paired.csv, pairs.csv and paired.md: every method's distance to 95 %% and 99 %% "
                   "against METHOD's (one of --methods) on the same world, start and seed, with bootstrap "
                   "intervals and paired p-values (docs/evaluation.md)")
    b.add_argument("--no-animation", action="store_true", help="report without the GIFs")
    b.add_argument("--embed", action="store_true", help="inline every image in report.html (one self-contained file)")
    b.add_argument("-q", "--quiet", action="store_true", help="no progress bar or progress lines")
    b.add_argument("--runner", default=None, help=argparse.SUPPRESS)  # None: the package's episode runner
    b.set_defaults(func=_bench)

    r = subparsers.add_parser(
        "report",
        help="results.csv, table.md, figures and report.html from episode folders",
        description="Find every episode folder (with result.json) under DIR and write results.csv, "
        "table.md (Table I), figures/ (Figures 4-9 and GIFs) and report.html into DIR (or --out).",
    )
    r.add_argument("dir", help="folder holding episode folders (searched recursively)")
    r.add_argument("--out", default=None, help="where to write (default: DIR)")
    r.add_argument("--no-animation", action="store_true", help="report without the GIFs")
    r.add_argument("--force", action="store_true",
                   help="write into an --out folder that is not empty and holds no episodes or report")
    r.add_argument("--embed", action="store_true", help="inline every image in report.html")
    r.add_argument("--paired-to", default=None, metavar="METHOD",
                   help="also paired.csv, pairs.csv and paired.md: every method against METHOD on the same "
                   "world, start and seed (docs/evaluation.md)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar or progress lines")
    r.set_defaults(func=_report)


def _write_report(root: Path, out: Path | None, animate: bool, embed: bool, progress: bool = True,
                  paired_to: str | None = None, command: str | None = None) -> Path:
    """The report, its steps shown as a bar on a terminal, else a line every few seconds."""
    from vlmexplore.eval.report import build_report
    from vlmexplore.runner.progress import auto_ticker

    ticker = auto_ticker("report", enabled=progress)
    try:
        made = build_report(root, out, animate=animate, embed=embed, progress=ticker.set, paired_to=paired_to,
                            command=command)
    finally:
        ticker.close()
    return Path(made["html"])


def _bench(args: argparse.Namespace) -> int:
    from vlmexplore.eval.bench import plan_bench, run_bench
    from vlmexplore.eval.executors import DEFAULT_RUNNER

    if args.workers is not None and args.workers < 1:
        raise UserError("--workers must be at least 1")
    given = given_vlm_flags(args)
    if given and "vlm" not in [m.strip() for m in args.methods.split(",")]:
        raise UserError(unused_vlm_flags(given, "--methods vlm", f"--methods is {shorten(args.methods, 80)}",
                                         "add vlm to --methods or drop them"))
    if args.paired_to is not None:
        if args.no_report:
            raise UserError("--paired-to is written with the report: drop --no-report")
        labels = [m.strip() for m in args.methods.split(",") if m.strip()]
        if args.paired_to not in labels:
            raise UserError(f"--paired-to {shorten(args.paired_to, 40)} is not one of --methods ({shorten(args.methods, 80)})")
    plan = plan_bench(
        args.worlds, args.methods, args.seeds, args.out, preset=args.preset, config_file=args.config_file,
        overrides=config_overrides(args), max_distance=args.max_distance, retry_failed=args.retry_failed,
        runner=args.runner or DEFAULT_RUNNER,
        random_start=args.random_start, force=args.force,
    )
    address = args.ray_address or os.environ.get("RAY_ADDRESS") or None
    try:
        stats = run_bench(plan, workers=args.workers, executor=args.executor, ray_address=address,
                          progress=not args.quiet)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM or SIGHUP (see vlmexplore.util.signals)
        print(interrupted_line(plan), file=sys.stderr)
        return signals.exit_status()
    for line in stats["failures"][:10]:
        print(f"failed: {line}", file=sys.stderr)
    tail = ""
    if not args.no_report:
        try:
            html = _write_report(plan.out, None, animate=not args.no_animation, embed=args.embed,
                                 progress=not args.quiet, paired_to=args.paired_to, command=_bench_command(args))
        except KeyboardInterrupt:
            print(interrupted_line(plan, during_report=True), file=sys.stderr)
            return signals.exit_status()
        tail = f"; report: {html}" + ("; paired: paired.md" if args.paired_to else "")
    print(f"bench: {stats['total']} episodes ({stats['skipped']} already done, {stats['ok']} ok, "
          f"{stats['failed']} failed) in {stats['seconds']:.1f} s on {stats['workers']} workers{tail}")
    return 1 if stats["failed"] else 0


def _bench_command(args: argparse.Namespace) -> str:
    """The bench's command line as it bears on the results (no workers, executor or display flags;
    the --vlm-* flags appear as the --set overrides they stand for)."""
    parts = ["vlmexplore", "bench", "--worlds", args.worlds, "--methods", args.methods, "--seeds", str(args.seeds)]
    if args.preset != "default":
        parts += ["--preset", args.preset]
    if args.config_file:
        parts += ["--config", args.config_file]
    for item in config_overrides(args):
        parts += ["--set", item]
    if args.max_distance is not None:
        parts += ["--max-distance", f"{args.max_distance:g}"]
    if args.random_start:
        parts.append("--random-start")
    parts += ["--out", args.out, "--paired-to", args.paired_to]
    return shlex.join(parts)


def interrupted_line(plan: BenchPlan, during_report: bool = False) -> str:
    """What an interrupted bench kept and how to go on: finished episodes stay, the ones that were
    running are run again by the same command; the report can be written on its own."""
    from vlmexplore.eval.executors import is_done

    kept = len(plan.skipped) + sum(is_done(plan.out / t.key) for t in plan.tasks)
    how = f" ({signals.received_name()})" if signals.received_name() else ""
    if during_report:
        return (f"bench: interrupted{how} while writing the report: all {kept} of {plan.total} episodes are kept "
                f"in {plan.out}; 'vlmexplore report {plan.out}' writes the report")
    return (f"bench: interrupted{how} with {kept} of {plan.total} episodes finished and kept in {plan.out}; the "
            f"episodes that were running are dropped and no report was written. Run the same command again to "
            f"resume (finished episodes are skipped), or 'vlmexplore report {plan.out}' for a report of what "
            f"was kept")


def _report(args: argparse.Namespace) -> int:
    from vlmexplore.runner.outdir import check_out_dir

    root = Path(args.dir)
    if not root.is_dir():
        raise UserError(f"not a folder: {root}")
    # the report goes into DIR unless --out: DIR is the user's choice, --out must not hold their files
    check_out_dir(args.out or root, flag="--out" if args.out else "DIR", force=args.force or not args.out, kind="report")
    command = None
    if args.paired_to is not None:
        command = shlex.join(["vlmexplore", "report", args.dir, *(["--out", args.out] if args.out else []),
                              "--paired-to", args.paired_to])
    html = _write_report(root, Path(args.out) if args.out else None, animate=not args.no_animation, embed=args.embed,
                         progress=not args.quiet, paired_to=args.paired_to, command=command)
    print(f"report: {html}")
    return 0
