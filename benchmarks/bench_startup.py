"""Start-up of the command line: how long before the first line, and a whole small episode.

    python benchmarks/bench_startup.py [--repeat N] [--imports] [--baseline-src ../old-checkout/src]

Runs the real ``vlmexplore`` in fresh processes (each as a user starts it) and prints medians over
``--repeat`` runs (default 7) of

- ``vlmexplore --help`` and ``vlmexplore explore --help``: building the parser of every command;
- the first line of ``vlmexplore explore --world tb3_sandbox`` (stderr, ``progress: starting ...``),
  from the process's start;
- the whole of that episode (a 0.2 s episode: the rest is start-up and writing its folder);

the last two as wall time and as the CPU time (user + system) the process had used by then (at the
first line read from ``/proc``, Linux only). The targets: the first line under 1 s and the
tb3_sandbox run under 2 s on an idle machine. On a shared machine the wall times grow with the
other work and the CPU times much less (they are close to an idle machine's wall times): both are
printed, with the load average. ``--imports`` adds the ten slowest imports of the episode's
process (``python -X importtime``, cumulative); ``--baseline-src`` runs another tree's code too,
interleaved with this one's, so that both see the same load. The compiled kernels' cache (``util/jit.py``) is warmed by
one run first, as any run after the first one after installing finds it.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = [sys.executable, "-m", "vlmexplore.commands.main"]
TARGETS = {"first line of explore": 1.0, "tb3_sandbox episode": 2.0}


def _cpu_children() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _cpu_of(pid: int) -> float | None:
    """CPU seconds (user + system) a running process has used so far (Linux ``/proc``), or None."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def timed(args: list[str], env: dict[str, str],
          first_line: bool = False) -> tuple[float, float | None, float, float | None]:
    """(wall s, s to the first stderr line or None, CPU s, CPU s at the first line or None) of one
    run of ``args``."""
    cpu0 = _cpu_children()
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stderr is not None
    first = first_cpu = None
    if first_line:
        line = proc.stderr.readline()
        if line:
            first, first_cpu = time.perf_counter() - t0, _cpu_of(proc.pid)
    proc.stderr.read()
    rc = proc.wait()
    wall = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"{' '.join(args)} exited with {rc}")
    return wall, first, _cpu_children() - cpu0, first_cpu


def slowest_imports(args: list[str], env: dict[str, str], n: int = 10) -> list[tuple[float, str]]:
    proc = subprocess.run([sys.executable, "-X", "importtime", *args[1:]], capture_output=True, text=True, env=env)
    rows = []
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+\d+ \|\s+(\d+) \|( *)(\S+)", line)
        if m and len(m.group(2)) <= 3:  # a module imported by our code or one level below
            rows.append((int(m.group(1)) / 1e6, m.group(3)))
    return sorted(rows, reverse=True)[:n]


NAMES = ("vlmexplore --help", "vlmexplore explore --help", "first line of explore", "first line of explore, CPU",
         "tb3_sandbox episode", "tb3_sandbox episode, CPU")


def one_round(rows: dict[str, list[float]], env: dict[str, str], episode: list[str]) -> None:
    rows["vlmexplore --help"].append(timed([*CLI, "--help"], env)[0])
    rows["vlmexplore explore --help"].append(timed([*CLI, "explore", "--help"], env)[0])
    wall, first, cpu, first_cpu = timed(episode, env, first_line=True)
    if first is not None:
        rows["first line of explore"].append(first)
    if first_cpu is not None:
        rows["first line of explore, CPU"].append(first_cpu)
    rows["tb3_sandbox episode"].append(wall)
    rows["tb3_sandbox episode, CPU"].append(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--imports", action="store_true", help="also the ten slowest imports of an episode")
    ap.add_argument("--baseline-src", default=None, metavar="DIR",
                    help="the src/ folder of another checkout: its code runs too, interleaved with this one")
    args = ap.parse_args()
    trees = {"this tree": os.environ.get("PYTHONPATH", "")}
    if args.baseline_src:
        trees = {"baseline": str(Path(args.baseline_src).resolve()), **trees}
    envs = {name: {**os.environ, "PYTHONPATH": path} for name, path in trees.items()}
    work = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    try:
        def episode(tree: str, k: int) -> list[str]:
            return [*CLI, "explore", "--world", "tb3_sandbox", "--out", str(work / f"{tree}-{k}")]

        for tree, env in envs.items():
            timed(episode(tree, -1), env)  # the kernels' cache, as any run but the very first finds it
        rows = {tree: {name: [] for name in NAMES} for tree in envs}
        for k in range(args.repeat):  # interleaved: both trees see the same load
            for tree, env in envs.items():
                one_round(rows[tree], env, episode(tree, k))
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"start-up, medians of {args.repeat} runs ({os.cpu_count()} cores, load average {load:.1f}):")
        print(f"  {'':28s} " + "".join(f"{tree:>14s}" for tree in envs))
        for name in NAMES:
            cells = [statistics.median(rows[t][name]) if rows[t][name] else float("nan") for t in envs]
            target = TARGETS.get(name)
            tail = f"   target < {target:g} s on an idle machine" if target else ""
            print(f"  {name:28s} " + "".join(f"{c:12.2f} s" for c in cells) + tail)
        if args.imports:
            print("slowest imports of this tree's episode process (cumulative s):")
            for secs, mod in slowest_imports(episode("this tree", args.repeat), envs["this tree"]):
                print(f"  {secs:6.3f}  {mod}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
