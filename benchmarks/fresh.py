"""Fresh generated buildings for the benchmarks: sets no rule of the loop was tuned on."""

from __future__ import annotations

import random

STYLES = ("apartment", "office", "large")


def fresh_worlds(n: int, seed: int) -> list[str]:
    """``fresh:N:SEED``: N furnished generated buildings drawn from SEED (the three styles in turn,
    sides of 10 to 35 m, building seeds from 100000 x SEED on)."""
    rng = random.Random(seed)
    return [f"generated:{STYLES[i % 3]}:{100000 * seed + i}:{rng.randint(10, 35)}x{rng.randint(10, 35)}"
            for i in range(n)]


def parse_fresh(item: str) -> list[str]:
    """The worlds of a ``fresh:N:SEED`` argument; SystemExit with a one-line message when malformed."""
    try:
        _, n, seed = item.split(":")
        return fresh_worlds(int(n), int(seed))
    except ValueError:
        raise SystemExit(f"{item}: give fresh:N:SEED, e.g. fresh:40:11") from None
