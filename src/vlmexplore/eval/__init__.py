"""Evaluation: everything that reads episode folders (``result.json``, ``trajectory.csv``, ...).

- :mod:`.metrics`: one row per episode (coverage, distance, d90/d95/d99, times, VLM use, revisits).
- :mod:`.revisit`: the paper's revisit histogram.
- :mod:`.plots`, :mod:`.animate`, :mod:`.report`: the paper's figures, GIFs, ``table.md`` and
  ``report.html``; :mod:`.groups`: what the report keeps apart (method, preset, config
  differences, replays).
- :mod:`.bench`, :mod:`.executors`: ``vlmexplore bench`` (worlds x methods x seeds, resumable,
  local processes or Ray).
- :mod:`.oracle`: the reference tour distance on the ground truth.

Nothing here reaches into a running explorer: a new metric is a function of an episode folder,
added to :mod:`.metrics` with a test on a hand-made folder (docs/evaluation.md).
"""
