"""Start-up of the command line: how long before the first line, and a whole small episode.

    python benchmarks/bench_startup.py [--repeat N] [--imports]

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
process (``python -X importtime``, cumulative). The compiled kernels' cache (``util/jit.py``) is warmed by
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


def timed(args: list[str], first_line: bool = False) -> tuple[float, float | None, float, float | None]:
    """(wall s, s to the first stderr line or None, CPU s, CPU s at the first line or None) of one
    run of ``args``."""
    cpu0 = _cpu_children()
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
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


def slowest_imports(args: list[str], n: int = 10) -> list[tuple[float, str]]:
    proc = subprocess.run([sys.executable, "-X", "importtime", *args[1:]], capture_output=True, text=True)
    rows = []
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+\d+ \|\s+(\d+) \|( *)(\S+)", line)
        if m and len(m.group(2)) <= 3:  # a module imported by our code or one level below
            rows.append((int(m.group(1)) / 1e6, m.group(3)))
    return sorted(rows, reverse=True)[:n]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--imports", action="store_true", help="also the ten slowest imports of an episode")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    try:
        def episode(k: int) -> list[str]:
            return [*CLI, "explore", "--world", "tb3_sandbox", "--out", str(work / f"ep{k}")]

        timed(episode(-1))  # the kernels' cache, as any run but the very first finds it
        rows: dict[str, list[float]] = {k: [] for k in ("vlmexplore --help", "vlmexplore explore --help",
                                                        "first line of explore", "first line of explore, CPU",
                                                        "tb3_sandbox episode", "tb3_sandbox episode, CPU")}
        for k in range(args.repeat):
            rows["vlmexplore --help"].append(timed([*CLI, "--help"])[0])
            rows["vlmexplore explore --help"].append(timed([*CLI, "explore", "--help"])[0])
            wall, first, cpu, first_cpu = timed(episode(k), first_line=True)
            if first is not None:
                rows["first line of explore"].append(first)
            if first_cpu is not None:
                rows["first line of explore, CPU"].append(first_cpu)
            rows["tb3_sandbox episode"].append(wall)
            rows["tb3_sandbox episode, CPU"].append(cpu)
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"start-up, medians of {args.repeat} runs ({os.cpu_count()} cores, load average {load:.1f}):")
        for name, values in rows.items():
            if not values:
                continue
            target = TARGETS.get(name)
            tail = f"   target < {target:g} s on an idle machine" if target else ""
            print(f"  {name:28s} {statistics.median(values):6.2f} s  (min {min(values):.2f}){tail}")
        if args.imports:
            print("slowest imports of the episode's process (cumulative s):")
            for secs, mod in slowest_imports(episode(args.repeat)):
                print(f"  {secs:6.3f}  {mod}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
