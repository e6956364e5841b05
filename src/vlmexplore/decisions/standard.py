"""The standard decision set: which episodes it is made of, and the one command that remakes it.

33 worlds: the three real maps of the catalogue that a rollout explores in minutes (tb3_sandbox,
aws_small_house, depot; the 30 x 50 m warehouse would cost hours of forks) and 30 furnished
generated buildings, ten of each style, 10 to 20 m a side, seeds that no other benchmark of the
project uses; each from two seeded random starts, in the ``default`` preset::

    vlmexplore decisions make --standard --workers 2 --out src/vlmexplore/data/decisions/standard

The set records the package version, the loop configuration's hash and the full config; a test
fails when the shipped set's loop configuration is no longer the ``default`` preset's, so a change
of the loop cannot leave a stale set behind.
"""

from __future__ import annotations

APARTMENTS = [f"generated:apartment:{7101 + i}:{w}x{h}" for i, (w, h) in enumerate(
    [(10, 10), (11, 10), (12, 10), (12, 11), (13, 11), (14, 11), (14, 12), (15, 12), (15, 13), (16, 13)])]
OFFICES = [f"generated:office:{7201 + i}:{w}x{h}" for i, (w, h) in enumerate(
    [(12, 10), (12, 11), (13, 11), (14, 11), (14, 12), (15, 12), (16, 12), (16, 13), (17, 13), (18, 14)])]
LARGE = [f"generated:large:{7301 + i}:{w}x{h}" for i, (w, h) in enumerate(
    [(14, 12), (15, 12), (15, 13), (16, 13), (16, 14), (17, 14), (18, 14), (18, 15), (19, 15), (20, 16)])]
REAL = ["tb3_sandbox", "aws_small_house", "depot"]
WORLDS: list[str] = REAL + APARTMENTS + OFFICES + LARGE
SEEDS: list[int] = [0, 1]
RANDOM_START = True
PRESET = "default"
COMMAND = "vlmexplore decisions make --standard --workers 2 --out src/vlmexplore/data/decisions/standard"
