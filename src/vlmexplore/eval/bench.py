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
from vlmexplore.runner.episode import make_run_config
from vlmexplore.runner.outdir import check_out_dir
from vlmexplore.runner.progress import LogTicker, is_terminal
from vlmexplore.runner.registry import METHODS, SELECTORS, preflight
from vlmexplore.util.suggest import unknown_name
from vlmexplore.util.text import clip
from vlmexplore.worlds.catalogue import expand_world_set, load_world
from vlmexplore.worlds.label import GENERIC_STEMS, WORLD_SUFFIXES, clean_label, is_world_file, world_label
from vlmexplore.worlds.resample import resample
from vlmexplore.worlds.start import resolve_start


class BenchError(UserError):
    pass


def expand_worlds(spec: str) -> list[tuple[str, str]]:
    """``--worlds``: comma-separated names, files or folders -> [(label, world argument)].

    A folder means every *.yaml / *.yml / *.json under it (recursively). Every world is labelled by
    :func:`~vlmexplore.worlds.label.world_label`, the same however it is spelled (``depot`` for
    ``nav2/depot.yaml``, ``brsu-c069`` for ``brsu-c069/map.yaml``, ``office`` for the catalogue
    name); two different maps with the same label get the name of the folder above
    (``x-room``, ``y-room``). Naming one world twice is an error."""
    items = [w for s in spec.split(",") if s.strip() for w in expand_world_set(s.strip())]  # "real" -> its worlds
    if not items:
        raise BenchError("--worlds is empty")
    out: list[tuple[str, str]] = []
    for item in items:
        p = Path(item).expanduser()
        if p.is_dir():
            found = sorted(q for q in p.rglob("*") if q.suffix.lower() in WORLD_SUFFIXES and q.is_file())
            if not found:
                raise BenchError(f"no world files (*.yaml, *.json) under {p}")
            out.extend((world_label(str(q.resolve())), str(q.resolve())) for q in found)
        elif is_world_file(item) or p.exists() or "/" in item or os.sep in item:
            if not p.exists():
                raise BenchError(f"--worlds: no such world file or folder: {clip(item, 100)}")
            out.append((world_label(str(p.resolve())), str(p.resolve())))
        else:
            out.append((world_label(item), item))
    for k, (lab, arg) in enumerate(out):
        if arg in (a for _, a in out[:k]):
            raise BenchError(f"--worlds names the world {lab!r} twice ({arg})")
    # different maps with the same label: told apart by the folder above the one that named them
    labels = [lab for lab, _ in out]
    for k, (lab, arg) in enumerate(out):
        if labels.count(lab) > 1 and Path(arg).is_absolute():
            q = Path(arg)
            above = q.parent.parent if q.stem.lower() in GENERIC_STEMS else q.parent
            out[k] = (clean_label(f"{above.name}-{lab}"), arg)
    seen: dict[str, int] = {}
    for k, (lab, arg) in enumerate(out):
        n = seen.get(lab, 0)
        seen[lab] = n + 1
        if n:
            out[k] = (f"{lab}-{n + 1}", arg)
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
            raise BenchError(unknown_name("method", item, set(SELECTORS) | set(METHODS)))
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
    random_start: bool = False,
    force: bool = False,
) -> BenchPlan:
    """Every episode of the matrix, after checking every input (see :func:`check_inputs`): a mistake
    is one line before anything runs or any folder is made."""
    check_out_dir(out, flag="--out", force=force, kind="bench")
    root = Path(out).expanduser().resolve()
    if config_file and not Path(config_file).exists():
        raise BenchError(f"config file not found: {config_file}")
    if max_distance is not None and not max_distance > 0:
        raise BenchError("--max-distance must be positive")
    world_list, method_list, seed_list = expand_worlds(worlds), expand_methods(methods), expand_seeds(seeds)
    if runner == DEFAULT_RUNNER:  # another runner reads its own inputs
        check_inputs(world_list, method_list, preset, config_file, list(overrides or []), max_distance, random_start)
    plan = BenchPlan(out=root)
    for wlabel, warg in world_list:
        for mlabel, method, selector in method_list:
            for seed in seed_list:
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
                    replace_failed=retry_failed, random_start=random_start,
                ))
    return plan


def check_inputs(worlds: list[tuple[str, str]], methods: list[tuple[str, str, str]], preset: str,
                 config_file: str | None, overrides: list[str], max_distance: float | None,
                 random_start: bool) -> None:
    """What every episode will need, resolved once before the first one: the config, each world
    (loaded, with its start pose checked unless the seeds choose starts), and the VLM provider when
    a method asks for one (built and asked once, as :func:`vlmexplore.vlm.preflight.check` does
    before an episode: an unreachable server, an unknown model or a refused key is found here, not
    by every episode in turn). Raises the one-line UserError an episode would have failed with."""
    cfg = make_run_config(preset, config_file, overrides, max_distance)
    for _label, arg in worlds:
        world = load_world(arg)
        if not random_start:
            resolve_start(resample(world, cfg.sim.grid_cell_m), None, cfg.sim.robot_radius_m)
    # A VLM's check: the name, the SDK, the key, the URL; then one request: server, key and model.
    for selector in sorted({selector for _, method, selector in methods if method == "frontier"}):
        preflight(selector, cfg)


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
    """Run a plan; returns counts and timings. The report is written by the caller.

    ``progress``: a bar when stderr is a terminal, else a line every few seconds
    (``bench: 3/12 episodes (2 already done), 3 ok, 0 failed; last ... (41 s)``)."""
    from tqdm import tqdm

    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    counts = {"ok": 0, "failed": 0, "duplicate": 0}
    failures: list[str] = []
    with bench_lock(plan.out):
        clean_partials(plan.out)
        tty = progress and is_terminal(sys.stderr)
        bar = tqdm(total=plan.total, initial=len(plan.skipped), unit="ep", disable=not tty,
                   file=sys.stderr, dynamic_ncols=True, desc="bench")
        lines = LogTicker("bench") if progress and not tty else None
        done = [len(plan.skipped)]
        last_text = [""]

        def show() -> None:
            if lines is not None:
                lines.set(f"{done[0]}/{plan.total} episodes ({len(plan.skipped)} already done), "
                          f"{counts['ok']} ok, {counts['failed']} failed on {workers} workers" + last_text[0])

        def on_done(task: Task, summary: Summary) -> None:
            if summary.get("state") == "duplicate":
                counts["duplicate"] += 1
            elif summary.get("status") == "ok":
                counts["ok"] += 1
            else:
                counts["failed"] += 1
                failures.append(f"{task.key}: {summary.get('error')}")
            done[0] += 1
            bar.update(1)
            cov = summary.get("coverage")
            last = f"{task.key}" + (f" {100 * cov:.0f}%" if isinstance(cov, (int, float)) else "")
            last_text[0] = f"; last {last}"
            bar.set_postfix_str(f"ok {counts['ok']} failed {counts['failed']} last {last}", refresh=False)
            show()

        show()
        try:
            if executor == "local":
                run_local(plan.tasks, workers, on_done)
            elif executor == "ray":
                run_ray(plan.tasks, workers, on_done, ray_address)
            else:
                raise BenchError(f"unknown executor {executor!r}; choose local or ray")
        finally:
            bar.close()
            if lines is not None:
                lines.close()
            clean_partials(plan.out)
    return {
        "total": plan.total, "skipped": len(plan.skipped), "ran": len(plan.tasks), **counts,
        "failures": failures, "seconds": time.perf_counter() - t0, "workers": workers,
    }
