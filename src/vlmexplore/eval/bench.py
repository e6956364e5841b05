"""``vlmexplore bench``: worlds x methods x seeds, resumable, in parallel, then the report.

Each episode goes to ``OUT/<world>__<method>__seed<N>/``, written atomically (see
:mod:`vlmexplore.eval.executors`). Run again with the same ``--out`` and finished episodes are
skipped: an interrupted or crashed bench resumes and loses nothing. A folder with
``status: failed`` counts as finished unless ``--retry-failed``; an episode that ended
``interrupted`` (Ctrl-C reached it) is run again.
"""

from __future__ import annotations

import fcntl
import os
import re
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vlmexplore.core.errors import UserError
from vlmexplore.eval.executors import (
    DEFAULT_RUNNER,
    Summary,
    Task,
    clean_partials,
    is_done,
    run_local,
    run_ray,
)
from vlmexplore.runner.registry import METHODS, SELECTORS
from vlmexplore.worlds.catalogue import expand_world_set

WORLD_SUFFIXES = (".yaml", ".yml", ".json")


class BenchError(UserError):
    pass


def _label(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-_.") or "world"


def expand_worlds(spec: str) -> list[tuple[str, str]]:
    """``--worlds``: comma-separated names, files or folders -> [(label, world argument)].

    A folder means every *.yaml / *.yml / *.json under it (recursively), labelled by its path
    relative to the folder (``nav2-depot``); a file is labelled by its name (with its parent's
    name when two files share one); a name is passed through as it is."""
    items = [w for s in spec.split(",") if s.strip() for w in expand_world_set(s.strip())]  # "real" -> its worlds
    if not items:
        raise BenchError("--worlds is empty")
    out: list[tuple[str, str]] = []
    files: list[Path] = []
    for item in items:
        p = Path(item).expanduser()
        if p.is_dir():
            found = sorted(q for q in p.rglob("*") if q.suffix.lower() in WORLD_SUFFIXES and q.is_file())
            if not found:
                raise BenchError(f"no world files (*.yaml, *.json) under {p}")
            for q in found:
                parts = list(q.relative_to(p).with_suffix("").parts)
                if len(parts) > 1 and parts[-1].lower() == "map":  # aws_small_house/map.yaml -> aws_small_house
                    parts = parts[:-1]
                out.append((_label("-".join(parts)), str(q.resolve())))
        elif p.suffix.lower() in WORLD_SUFFIXES or p.exists():
            if not p.exists():
                raise BenchError(f"world file not found: {p}")
            files.append(p)
            out.append(("", str(p.resolve())))
        else:
            out.append((_label(item), item))
    # label files: stem, or parent-stem where stems collide
    stems = [Path(a).stem for lab, a in out if not lab]
    for i, (lab, arg) in enumerate(out):
        if not lab:
            q = Path(arg)
            name = q.stem if stems.count(q.stem) == 1 else f"{q.parent.name}-{q.stem}"
            out[i] = (_label(name), arg)
    seen: dict[str, int] = {}
    for i, (lab, arg) in enumerate(out):
        n = seen.get(lab, 0)
        seen[lab] = n + 1
        if n:
            out[i] = (f"{lab}-{n + 1}", arg)
    return out


def expand_methods(spec: str) -> list[tuple[str, str, str]]:
    """``--methods``: a selector name means the paper's loop with that selector, a method name that
    method -> [(label, method, selector)]."""
    items = [s.strip() for s in spec.split(",") if s.strip()]
    if not items:
        raise BenchError("--methods is empty")
    out = []
    for item in items:
        if item in SELECTORS:
            out.append((item, "frontier", item))
        elif item in METHODS:
            out.append((item, item, "nearest"))
        else:
            names = sorted(set(SELECTORS) | set(METHODS))
            raise BenchError(f"unknown method {item!r}; choose from {', '.join(names)}")
    if len({lab for lab, _, _ in out}) != len(out):
        raise BenchError("--methods names a method twice")
    return out


def expand_seeds(spec: str | int) -> list[int]:
    """``--seeds N`` means 0..N-1; ``--seeds 3,7,11`` those seeds."""
    text = str(spec).strip()
    try:
        if "," in text:
            seeds = [int(s) for s in text.split(",") if s.strip()]
        else:
            n = int(text)
            if n < 1:
                raise BenchError("--seeds must be at least 1")
            seeds = list(range(n))
    except ValueError:
        raise BenchError(f"--seeds expects a count or a comma-separated list, got {text!r}") from None
    if len(set(seeds)) != len(seeds):
        raise BenchError("--seeds repeats a seed")
    return seeds


@dataclass
class BenchPlan:
    out: Path
    tasks: list[Task] = field(default_factory=list)  # to run
    skipped: list[str] = field(default_factory=list)  # already done
    total: int = 0


def plan_bench(
    worlds: str,
    methods: str,
    seeds: str | int,
    out: str | Path,
    preset: str = "default",
    config_file: str | None = None,
    overrides: list[str] | None = None,
    max_distance: float | None = None,
    retry_failed: bool = False,
    runner: str = DEFAULT_RUNNER,
) -> BenchPlan:
    root = Path(out).expanduser().resolve()
    if config_file and not Path(config_file).exists():
        raise BenchError(f"config file not found: {config_file}")
    if max_distance is not None and not max_distance > 0:
        raise BenchError("--max-distance must be positive")
    plan = BenchPlan(out=root)
    for wlabel, warg in expand_worlds(worlds):
        for mlabel, method, selector in expand_methods(methods):
            for seed in expand_seeds(seeds):
                key = f"{wlabel}__{mlabel}__seed{seed}"
                plan.total += 1
                if is_done(root / key, retry_failed):
                    plan.skipped.append(key)
                    continue
                plan.tasks.append(Task(
                    key=key, out_root=str(root), world=warg, world_label=wlabel, method_label=mlabel,
                    method=method, selector=selector, seed=seed, preset=preset,
                    config_file=str(Path(config_file).resolve()) if config_file else None,
                    overrides=list(overrides or []), max_distance=max_distance, runner=runner,
                    replace_failed=retry_failed,
                ))
    return plan


@contextmanager
def bench_lock(root: Path) -> Iterator[None]:
    """One bench per --out at a time. The lock file is removed when the bench ends; a killed bench
    releases the lock with its process, and the next bench takes over the file it left."""
    root.mkdir(parents=True, exist_ok=True)
    path = root / ".bench.lock"
    while True:
        fh = path.open("a+")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise BenchError(f"another bench is running on {root}") from None
        try:
            same = os.stat(path).st_ino == os.fstat(fh.fileno()).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        fh.close()  # the bench that held it removed the file after we opened it: lock the new one
    try:
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield
    finally:
        try:
            path.unlink()  # while still holding the lock, so no other bench holds this file
        except FileNotFoundError:
            pass
        fh.close()


def run_bench(plan: BenchPlan, workers: int | None = None, executor: str = "local", ray_address: str | None = None,
              progress: bool = True) -> dict[str, Any]:
    """Run a plan; returns counts and timings. The report is written by the caller."""
    from tqdm import tqdm

    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    counts = {"ok": 0, "failed": 0, "duplicate": 0}
    failures: list[str] = []
    with bench_lock(plan.out):
        clean_partials(plan.out)
        bar = tqdm(total=plan.total, initial=len(plan.skipped), unit="ep", disable=not progress,
                   file=sys.stderr, dynamic_ncols=True, desc="bench")

        def on_done(task: Task, summary: Summary) -> None:
            if summary.get("state") == "duplicate":
                counts["duplicate"] += 1
            elif summary.get("status") == "ok":
                counts["ok"] += 1
            else:
                counts["failed"] += 1
                failures.append(f"{task.key}: {summary.get('error')}")
            bar.update(1)
            cov = summary.get("coverage")
            bar.set_postfix_str(
                f"ok {counts['ok']} failed {counts['failed']} last {task.key}"
                + (f" {100 * cov:.0f}%" if isinstance(cov, (int, float)) else ""), refresh=False)

        try:
            if executor == "local":
                run_local(plan.tasks, workers, on_done)
            elif executor == "ray":
                run_ray(plan.tasks, workers, on_done, ray_address)
            else:
                raise BenchError(f"unknown executor {executor!r}; choose local or ray")
        finally:
            bar.close()
            clean_partials(plan.out)
    return {
        "total": plan.total, "skipped": len(plan.skipped), "ran": len(plan.tasks), **counts,
        "failures": failures, "seconds": time.perf_counter() - t0, "workers": workers,
    }
