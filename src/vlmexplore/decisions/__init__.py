"""The offline decision benchmark: how good is one frontier choice, in metres.

- ``fmt``: the decision-set format (a folder with ``manifest.jsonl``, ``README.md`` and one
  blob per episode), its version, reading and checking it as untrusted data;
- ``make``: ``make_set`` runs ``rollout`` episodes and keeps every decision as data (pose,
  candidates, the robot's map, path and contours), with each candidate's continuation cost;
- ``score``: ``score_set`` puts each decision to any selector (a VLM included, a fresh chat per
  decision, candidates shuffled) and summarises the regret with intervals;
- ``standard``: the episodes of the standard set and the command that remakes it.

The standard set (``builtin_set()``, :mod:`vlmexplore.decisions.standard`) ships in the package.
"""

from vlmexplore.decisions.fmt import FORMAT, VERSION, builtin_set

__all__ = ["FORMAT", "VERSION", "builtin_set"]
