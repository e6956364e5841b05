"""What a run costs against a real llama.cpp server on this machine, with the default settings.

Starts ``python -m llama_cpp.server`` (llama-cpp-python) with a model (see ``tests/llamacpp.py``:
``VLMEXPLORE_LLAMA_PYTHON``, ``VLMEXPLORE_LLAMA_MODEL``, or the Gemma 3 270M from PyPI installed
beside the server), then times ``vlmexplore vlm check``, the check before a run with the defaults,
one ``explore --selector vlm`` and one ``decisions score`` on a small decision set, and prints per
request: latency (mean, max, against ``vlm.timeout_s``), output tokens, and every count.

    python benchmarks/bench_llamacpp.py [--world tb3_sandbox] [--n-ctx 4096] [--out DIR]

``benchmarks/llamacpp.sh`` installs everything and runs this.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from llamacpp import llama_server, model_file, server_python  # noqa: E402


def _cli(*args: str) -> tuple[int, float, str]:
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "vlmexplore.commands.main", *args], capture_output=True, text=True)
    return p.returncode, time.monotonic() - t0, (p.stdout + p.stderr).strip()


def _exchanges(folder: Path) -> list[dict]:
    return [json.loads(x) for f in sorted(folder.rglob("exchanges.jsonl")) for x in f.read_text().splitlines()]


def _figures(label: str, ex: list[dict], wall: float) -> None:
    lat = [e["latency_s"] for e in ex]
    errors: dict[str, int] = {}
    for e in ex:
        if e["error"]:
            errors[e["error"]["kind"]] = errors.get(e["error"]["kind"], 0) + 1
    out = [e["tokens_out"] for e in ex if not e["error"]]
    inp = [e["tokens_in"] for e in ex if not e["error"]]
    if not lat:
        print(f"{label}: no request recorded")
        return
    print(f"{label}: {len(ex)} requests in {wall:.0f} s; latency mean {statistics.fmean(lat):.1f} s, "
          f"max {max(lat):.1f} s (vlm.timeout_s 60); tokens in mean {statistics.fmean(inp) if inp else 0:.0f}, "
          f"out mean {statistics.fmean(out) if out else 0:.0f} (max {max(out, default=0)}); "
          f"faults {errors or 'none'}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--world", default="tb3_sandbox")
    ap.add_argument("--n-ctx", type=int, default=4096, help="the server's context (the issue's 4096)")
    ap.add_argument("--out", default=None, help="folder for the runs (default: a temporary one)")
    args = ap.parse_args()
    python, why = server_python()
    if python is None:
        print(f"bench_llamacpp: skipped: {why}")
        return 0
    work = Path(args.out or tempfile.mkdtemp(prefix="bench-llamacpp-"))
    work.mkdir(parents=True, exist_ok=True)
    model, why = model_file(python, work / "model")
    if model is None:
        print(f"bench_llamacpp: skipped: {why}")
        return 0
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; model {model.name}, "
          f"n_ctx {args.n_ctx}")
    t0 = time.monotonic()
    with llama_server(python, model, n_ctx=args.n_ctx, log=work / "server.log") as url:
        print(f"server up in {time.monotonic() - t0:.1f} s at {url}")
        vlm = ["--selector", "vlm", "--vlm-provider", "openai", "--vlm-base-url", url]
        rc, wall, text = _cli("vlm", "check", "--vlm-provider", "openai", "--vlm-base-url", url)
        print(f"vlm check: exit {rc} in {wall:.1f} s: {text.splitlines()[-1]}")
        rc, wall, text = _cli("explore", "--world", args.world, *vlm, "--out", str(work / "refused"), "--quiet")
        print(f"explore with the defaults: exit {rc} in {wall:.1f} s: {text.splitlines()[-1]}")
        ep = work / "explore"
        text_only = ["--set", "vlm.send_images=false"]  # this model reads no image
        rc, wall, text = _cli("explore", "--world", args.world, *vlm, "--vlm-check", "models", *text_only,
                              "--out", str(ep), "--quiet", "--force")
        print(f"explore --vlm-check models --set vlm.send_images=false: exit {rc}: "
              f"{text.splitlines()[-1] if text else ''}")
        if (ep / "vlm").is_dir():
            _figures("  explore", _exchanges(ep / "vlm"), wall)
        the_set, score = work / "set", work / "score"
        _cli("decisions", "make", "--worlds", args.world, "--seeds", "1", "--out", str(the_set), "--force",
             "--image-format", "jpeg")
        rc, wall, text = _cli("decisions", "score", str(the_set), *vlm[2:], "--selector", "vlm",
                              "--set", "vlm.check=models", *text_only, "--set", "vlm.stream=false",
                              "--out", str(score), "-q")
        print(f"decisions score (unstreamed, so the server counts the prompt): exit {rc}")
        print("\n".join("  " + ln for ln in text.splitlines() if ln.startswith("|")))
        if score.is_dir():
            _figures("  decisions score", _exchanges(score), wall)
    print(f"runs kept in {work}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
