"""The offline decision benchmark: how good is one frontier choice, in metres.

- ``fmt``: the decision-set format (a folder with ``manifest.jsonl``, ``README.md`` and
  per-decision files), its version, reading and checking it;
- ``make``: ``make_set`` runs ``rollout`` episodes and writes every decision point as a VLM would
  have been asked it (prompt text, annotated map, one image per frontier), with each candidate's
  continuation distance and regret;
- ``score``: ``score_set`` puts each decision to any selector (a VLM included, in one chat per
  episode as in a run) and summarises the regret.

The built-in set (``builtin_set()``) is small enough to score a local model in about a minute.
"""

from vlmexplore.decisions.fmt import FORMAT, VERSION, builtin_set

__all__ = ["FORMAT", "VERSION", "builtin_set"]
