"""Exploration methods: whole strategies that drive a robot until they decide the building is explored.

- :mod:`.frontier_loop`: the paper's loop (360-degree spin, detect and filter frontiers, decide,
  navigate, blacklist, backtrack through decision points); the frontier to go to at a decision
  point comes from a :class:`~vlmexplore.core.ports.Selector` (``--selector``). Where the
  ``default`` preset departs from the paper, the loop asks :mod:`.frontier_departures`; the
  privileged look-ahead of the ``rollout`` reference is :mod:`.frontier_lookahead`.
- :mod:`.explore_lite`, :mod:`.nbv`, :mod:`.tour`: the baselines, each with its own frontier
  rule, goal choice, re-planning and stop rule, as the originals (docs/baselines.md).
- :mod:`.base`: the :class:`~vlmexplore.methods.base.Strategy` port and what the baselines share:
  the 360-degree spin, :class:`~vlmexplore.methods.base.PeriodicReplan` (re-planning while
  driving), the blacklist record and :class:`~vlmexplore.methods.base.StallReport`.

Adding a method
---------------
1. Create ``methods/mymethod.py``: a class with ``name = "mymethod"`` and
   ``run(robot, rec, stop) -> str`` (the ``Strategy`` protocol in ``methods/base.py``), and a
   factory::

       def make_method(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> MyMethod:
           return MyMethod(cfg, rng)

   ``run`` talks to the robot only through the ``Robot`` port (``pose``, ``occupancy``,
   ``rotate``, ``navigate(goal, monitor=...)``), so the same code runs in the simulator and on
   ROS. It calls ``stop()`` between goals and from the navigate monitor and returns its reason
   when it is not None; it writes each decision and every other happening as a typed line of
   ``runner/events.py`` (``rec.write(BaselineDecision(...))``, ``rec.write(Blacklisted(...))``); it returns a termination listed in ``runner/terminations.py``
   (``complete`` when its own stop rule fires). Grid helpers are in ``nav/gridops.py``,
   frontier detection in ``core/frontiers.py``. Randomness comes from ``rng`` only.
2. Register it with one line in ``METHODS`` in ``runner/registry.py``::

       "mymethod": "vlmexplore.methods.mymethod:make_method",

   ``--method mymethod`` then works in ``explore``, ``bench --methods`` and ``ros``.
3. Give its parameters defaults and units in their names (``max_goal_distance_m``), read from
   the config as the baselines read theirs (``explore_lite.py`` is the model), and document them
   in docs/PARAMETERS.md.
4. Test it against the scripted robot in ``tests/fakes/robot.py`` on a tiny hand-made grid, and
   end to end through ``vlmexplore explore --method mymethod`` on a catalogue world.
"""
