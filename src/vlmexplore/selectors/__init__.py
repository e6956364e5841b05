"""Frontier selectors for the paper's loop: at a decision point, pick one of the candidate frontiers.

- :mod:`.nearest`: the shortest path on the current map (the default).
- :mod:`.gain`: information gain (unknown area near the frontier) per metre of path.
- :mod:`.random_choice`: uniform, from the episode's seeded generator (``random``).
- :mod:`.vlm`: the paper's VLM selector, with a provider from :mod:`vlmexplore.vlm.providers` and
  a geometric fallback.
- :mod:`.rollout`: a privileged reference that tries each candidate in a copy of the simulated
  episode (simulation only).

Adding a selector
-----------------
1. Create ``selectors/myselector.py`` with a class that has ``name`` and the three methods of the
   ``Selector`` port (``core/ports.py``), and a factory::

       class MySelector:
           name = "mine"

           def choose(self, ctx: DecisionContext) -> Choice:
               i = ...  # an index into ctx.frontiers
               return Choice(index=i, reason="mine", reasoning="why, in words")

           def outcome(self, record: DecisionRecord) -> None:
               pass  # told whether the robot reached the chosen frontier

           def close(self) -> None:
               pass

       def make_selector(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> MySelector:
           return MySelector()

   ``DecisionContext`` holds the map, the pose, the trajectory, the candidate frontiers, the
   earlier decisions, the seeded ``rng``, ``path_distances()`` and ``capture(i)`` (an RGB image
   facing frontier i). Use nothing else: a selector never imports the simulator or ROS.
2. Register it with one line in ``SELECTORS`` in ``runner/registry.py``::

       "mine": "vlmexplore.selectors.myselector:make_selector",

   ``--selector mine`` then works in ``explore`` and ``ros``, and ``--methods mine`` in ``bench``.
3. Test ``choose`` on a hand-made ``DecisionContext`` (``tests/fakes/vlmctx.py`` builds one) and run
   it once end to end: ``vlmexplore explore --world office --selector mine``.
"""
