"""Where bench episodes run: local processes or a Ray cluster, with crash-safe folder writes.

Every episode runs into a private temp folder next to its final one (``.partial-<key>-<pid>-<hex>``
under the bench's ``--out``) and is published with one ``rename``: an episode folder either is
complete (it has ``result.json``) or does not exist. A failing episode (an exception in the
runner) is published with ``status: failed`` and its error; a worker process that dies (a crash,
the OOM killer) is found by the parent and recorded the same way; the rest go on.

Local: :class:`concurrent.futures.ProcessPoolExecutor` with the ``spawn`` start method, at most
``workers`` episodes in flight. When a worker dies the pool is broken and every episode then in
flight raises; those are re-run one at a time in a fresh one-worker pool, so only the episode
that really crashes is recorded as crashed. Workers ignore SIGINT and SIGHUP (a terminal sends
them to the whole process group; the parent handles them, and SIGTERM, as Ctrl-C, and kills the
workers) and exit when the parent dies (a watchdog thread), so a killed bench leaves no orphans writing.

Ray: the same task as a Ray remote function; the worker runs into its own local temp folder and
returns the folder as a tar.gz blob that the driver unpacks and publishes, so the cluster needs
no shared file system (only ``vlmexplore`` installed, and the worlds at the same paths or names).
"""

from __future__ import annotations

import importlib
import io
import json
import logging
import multiprocessing as mp
import os
import secrets
import shutil
import signal
import tarfile
import tempfile
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from vlmexplore import __version__
from vlmexplore.core.errors import UserError
from vlmexplore.eval.metrics import BENCH_FILE
from vlmexplore.runner.episode import EpisodeSpec
from vlmexplore.util.atomic import atomic_write, storage_failure
from vlmexplore.util.jsonsafe import jsonable
from vlmexplore.util.loader import load_attr

log = logging.getLogger(__name__)

DEFAULT_RUNNER = "vlmexplore.runner.episode:run_episode"
PARTIAL_PREFIX = ".partial-"
TRASH_PREFIX = ".trash-"

# Termination reasons that mean "not finished": such an episode is run again on resume.
UNFINISHED = {"interrupted"}


@dataclass
class Task:
    """One episode of a bench matrix (picklable; crosses process and machine boundaries)."""

    key: str  # folder name: world__method__seedN
    out_root: str  # the bench's --out
    world: str  # what EpisodeSpec.world gets (a name or a path)
    world_label: str
    method_label: str  # what the user typed: nearest, vlm, explore_lite, ...
    method: str  # registry method: frontier, explore_lite, nbv, tour
    selector: str
    seed: int
    preset: str = "default"
    config_file: str | None = None
    overrides: list[str] = field(default_factory=list)
    max_distance: float | None = None
    runner: str = DEFAULT_RUNNER
    replace_failed: bool = False
    random_start: bool = False  # the seed chooses the start pose (else the world's own start)

    def labels(self) -> dict[str, Any]:
        return {
            "key": self.key, "world": self.world_label, "world_arg": self.world, "method": self.method_label,
            "registry_method": self.method, "selector": self.selector, "seed": self.seed, "preset": self.preset,
            "overrides": list(self.overrides), "max_distance": self.max_distance, "runner": self.runner,
            "random_start": self.random_start,
        }


Summary = dict[str, Any]
OnDone = Callable[[Task, Summary], None]


# --------------------------------------------------------------------------------------------
# Episode folders


def read_result(folder: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_done(folder: Path, retry_failed: bool = False) -> bool:
    """True when ``folder`` holds a finished episode that a resumed bench must not run again."""
    res = read_result(folder)
    if res is None:
        return False
    if res.get("status", "ok") != "ok":
        return not retry_failed
    return str(res.get("termination", "")) not in UNFINISHED


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write(path, json.dumps(jsonable(data, digits=None), indent=1, default=str))


def failed_result(task: Task, error: str, partial: dict[str, Any] | None = None) -> dict[str, Any]:
    """result.json of an episode that did not finish (keeps what a partial result.json had)."""
    base: dict[str, Any] = dict(partial or {})
    base.update({
        "world": base.get("world") or task.world_label,
        "method": base.get("method") or task.method,
        "selector": base.get("selector") or task.selector,
        "preset": base.get("preset") or task.preset,
        "seed": task.seed,
        "status": "failed",
        "error": error,
    })
    base.setdefault("version", __version__)
    base.setdefault("termination", "error")
    return base


def new_partial(task: Task) -> Path:
    path = Path(task.out_root) / f"{PARTIAL_PREFIX}{task.key}-{os.getpid()}-{secrets.token_hex(3)}"
    path.mkdir(parents=True)
    return path


def publish(tmp: Path, task: Task) -> str:
    """Move a finished temp folder into place. Returns "published" or "duplicate" (another run of
    the same episode was published first, and this one is dropped)."""
    final = Path(task.out_root) / task.key
    if final.exists():
        if is_done(final, retry_failed=task.replace_failed):
            shutil.rmtree(tmp, ignore_errors=True)
            return "duplicate"
        trash = Path(task.out_root) / f"{TRASH_PREFIX}{task.key}-{os.getpid()}-{secrets.token_hex(3)}"
        os.replace(final, trash)
        os.replace(tmp, final)
        shutil.rmtree(trash, ignore_errors=True)
        return "published"
    try:
        os.rename(tmp, final)
    except OSError:  # someone published it between the check and the rename
        shutil.rmtree(tmp, ignore_errors=True)
        return "duplicate"
    return "published"


def summarize(task: Task, result: dict[str, Any], state: str = "published") -> Summary:
    return {
        "key": task.key, "status": result.get("status", "ok"), "termination": result.get("termination"),
        "coverage": result.get("coverage"), "distance_m": result.get("distance_m"),
        "wall_time_s": result.get("wall_time_s"), "error": result.get("error"), "state": state,
    }


def _make_spec(task: Task) -> Any:
    return EpisodeSpec(
        world=task.world, method=task.method, selector=task.selector, preset=task.preset, seed=task.seed,
        random_start=task.random_start, config_file=task.config_file, overrides=list(task.overrides),
        max_distance=task.max_distance,
    )


def run_into(task: Task, folder: Path) -> dict[str, Any]:
    """Run one episode into ``folder`` (which exists); never raises for an episode's failure.
    Afterwards ``folder`` holds a result.json (status ok or failed) and bench.json."""
    _write_json(folder / BENCH_FILE, task.labels())
    t0 = time.perf_counter()
    error: str | None = None
    returned: Any = None
    try:
        runner = load_attr(task.runner)
        returned = runner(_make_spec(task), folder, progress=False)
    except KeyboardInterrupt:
        error = "interrupted"
    except BaseException as exc:  # noqa: BLE001 - an episode's failure must not stop the bench
        if isinstance(exc, SystemExit) and exc.code in (0, None):
            error = "the episode called sys.exit()"
        else:  # a failed write (a full disk) says so in one line, naming the file
            error = storage_failure(exc) or f"{type(exc).__name__}: {exc}".strip()
        try:
            atomic_write(folder / "error.txt", traceback.format_exc())
        except OSError:  # the disk that failed the episode: its result.json is still tried
            pass
    result = read_result(folder)
    if result is None and isinstance(returned, dict) and error is None:
        result = dict(returned)
        _write_json(folder / "result.json", result)
    if error is not None or result is None:
        msg = error or "the episode wrote no result.json"
        result = failed_result(task, msg, result)
        result.setdefault("wall_time_s", time.perf_counter() - t0)
        _write_json(folder / "result.json", result)
    return result


def run_task(task: Task) -> Summary:
    """Run one episode into a temp folder under ``out_root`` and publish it (a worker's job)."""
    tmp = new_partial(task)
    result = run_into(task, tmp)
    state = publish(tmp, task)
    return summarize(task, result, state)


def record_crash(task: Task, message: str) -> Summary:
    """Publish a failed episode for a task whose worker died; salvages its partial folder."""
    root = Path(task.out_root)
    partials = sorted(root.glob(f"{PARTIAL_PREFIX}{task.key}-*"), key=lambda p: p.stat().st_mtime)
    tmp = partials[-1] if partials else new_partial(task)
    for extra in partials[:-1]:
        shutil.rmtree(extra, ignore_errors=True)
    _write_json(tmp / BENCH_FILE, task.labels())
    result = failed_result(task, message, read_result(tmp))
    _write_json(tmp / "result.json", result)
    return summarize(task, result, publish(tmp, task))


def clean_partials(root: Path) -> int:
    """Remove temp folders left by a killed bench; returns how many."""
    n = 0
    for p in list(root.glob(f"{PARTIAL_PREFIX}*")) + list(root.glob(f"{TRASH_PREFIX}*")):
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
            n += 1
    return n


# --------------------------------------------------------------------------------------------
# Local processes


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


def _worker_init(parent: int) -> None:
    # a terminal's Ctrl-C and hang-up reach the whole process group: the parent's to handle. SIGTERM
    # keeps its default: it is how the pool itself stops the workers left when one dies.
    for name in ("SIGINT", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_worker_init, initargs=(os.getpid(),)
    )


def _kill_pool(pool: ProcessPoolExecutor) -> None:
    procs = getattr(pool, "_processes", None) or {}
    for proc in list(procs.values()):
        try:
            proc.kill()
        except (OSError, AttributeError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)


CRASH_MESSAGE = "the worker process running this episode died (crash, kill or out of memory)"


def run_local(tasks: Iterable[Task], workers: int, on_done: OnDone) -> None:
    """Run ``tasks`` on ``workers`` spawned processes; ``on_done`` is called in this process."""
    queue: deque[Task] = deque(tasks)
    workers = max(1, int(workers))
    while queue:
        suspects: list[Task] = []
        pool = _pool(workers)
        running: dict[Future[Summary], Task] = {}
        try:
            broken = False
            while (queue or running) and not broken:
                while queue and len(running) < workers:
                    t = queue.popleft()
                    running[pool.submit(run_task, t)] = t
                done, _ = wait(list(running), return_when=FIRST_COMPLETED)
                for fut in done:
                    t = running.pop(fut)
                    try:
                        on_done(t, fut.result())
                    except BrokenProcessPool:
                        suspects.append(t)
                        broken = True
                    except Exception as exc:  # noqa: BLE001 - e.g. a task that cannot be pickled
                        on_done(t, record_crash(t, f"{type(exc).__name__}: {exc}"))
            if broken:
                suspects.extend(running.values())
                running.clear()
        except BaseException:
            _kill_pool(pool)
            raise
        pool.shutdown(wait=True)
        for t in suspects:  # re-run alone: only a task that crashes by itself is recorded as crashed
            solo = _pool(1)
            try:
                on_done(t, solo.submit(run_task, t).result())
            except BrokenProcessPool:
                on_done(t, record_crash(t, CRASH_MESSAGE))
            except BaseException:
                _kill_pool(solo)
                raise
            solo.shutdown(wait=True)


# --------------------------------------------------------------------------------------------
# Ray


def run_task_packed(task: Task) -> tuple[Summary, bytes]:
    """Ray's job: run into a local temp folder and return it as a tar.gz blob."""
    with tempfile.TemporaryDirectory(prefix="vlmexplore-") as tmpdir:
        folder = Path(tmpdir) / "episode"
        folder.mkdir()
        result = run_into(task, folder)
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w:gz") as tar:
            for p in sorted(folder.iterdir()):
                tar.add(p, arcname=p.name)
        return summarize(task, result, "ran"), buf.getvalue()


def unpack_and_publish(task: Task, blob: bytes) -> str:
    tmp = new_partial(task)
    with tarfile.open(fileobj=io.BytesIO(blob), mode="r:gz") as tar:
        for member in tar.getmembers():
            if not member.isfile() or "/" in member.name or member.name.startswith(".."):
                continue
            src = tar.extractfile(member)
            if src is not None:
                (tmp / member.name).write_bytes(src.read())
    return publish(tmp, task)


def _runner_path_env(tasks: list[Task]) -> dict[str, str]:
    """PYTHONPATH for Ray workers so that a runner outside the package (tests, user code) imports."""
    extra: list[str] = []
    for t in tasks:
        module = t.runner.partition(":")[0]
        if module.split(".")[0] == "vlmexplore":
            continue
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        file = getattr(mod, "__file__", None)
        if file:
            top = Path(file).resolve().parents[len(module.split(".")) - 1]
            if str(top) not in extra:
                extra.append(str(top))
    if not extra:
        return {}
    old = os.environ.get("PYTHONPATH", "")
    return {"PYTHONPATH": os.pathsep.join(extra + ([old] if old else []))}


def run_ray(tasks: Iterable[Task], workers: int | None, on_done: OnDone, address: str | None = None) -> None:
    """Run ``tasks`` as Ray tasks (one CPU each, no retries); ``address`` None starts a local Ray."""
    try:
        import ray
    except ImportError:
        raise UserError("--executor ray needs Ray: pip install 'vlmexplore[ray]'") from None
    task_list = list(tasks)
    if not task_list:
        return
    started = False
    if not ray.is_initialized():
        env = _runner_path_env(task_list)
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "ignore_reinit_error": True}
        if env:
            kwargs["runtime_env"] = {"env_vars": env}
        if address:
            kwargs["address"] = address
        elif workers:
            kwargs["num_cpus"] = int(workers)
        try:
            ray.init(**kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise UserError(f"cannot start or reach Ray{f' at {address}' if address else ''}: {exc}") from None
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_task_packed)
        cap = int(workers) if workers else max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue: deque[Task] = deque(task_list)
        running: dict[Any, Task] = {}
        while queue or running:
            while queue and len(running) < 2 * cap:  # keep the cluster busy while results stream back
                t = queue.popleft()
                running[remote.remote(t)] = t
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                t = running.pop(ref)
                try:
                    summary, blob = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - WorkerCrashedError, RayTaskError, ...
                    on_done(t, record_crash(t, f"{CRASH_MESSAGE} [ray: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}]"))
                    continue
                summary["state"] = unpack_and_publish(t, blob)
                on_done(t, summary)
    finally:
        if started:
            ray.shutdown()


def task_from_dict(data: dict[str, Any]) -> Task:
    return Task(**data)


def task_to_dict(task: Task) -> dict[str, Any]:
    return asdict(task)
