"""Navigation on the robot's own map: what stands in for move_base in the simulator, and grid helpers.

- :mod:`.costmap`: inflation of known obstacles by the robot radius (unknown cells stay traversable).
- :mod:`.planner`: the global planner (scikit-image ``MCP_Geometric`` on a window around the known area).
- :mod:`.navigator`: pure pursuit along the plan, re-planning and failure reasons (``NavResult``).
- :mod:`.gridops`: grid operations the methods and selectors share (reachability, distance fields,
  nearest cells, unknown area near a point).
- :mod:`.tsp`: the (A)TSP tour solver used by the ``tour`` baseline and the oracle.

Everything here takes an :class:`~vlmexplore.core.grid.OccupancyGrid` and poses in metres (REP 103)
and imports only :mod:`vlmexplore.core` and :mod:`vlmexplore.util`; see docs/simulator.md for the
navigation details.
"""
