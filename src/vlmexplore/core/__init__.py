"""The core: types and rules that know nothing of a simulator, a VLM vendor or ROS.

- ``grid``: ``OccupancyGrid`` (nav_msgs convention: int8 -1/0/100, row 0 at the lowest y)
- ``ports``: the interfaces (``Robot``, ``Selector``, ``Frontier``, ``DecisionContext``, ``Choice``, ...)
- ``config``: typed configuration, presets, YAML and ``--set`` overrides
- ``errors``: ``UserError`` (one line, exit 2)
- ``frontiers``: frontier detection and filtering (the paper's Section III-B)
- ``memory``: the decision-point list and the blacklist (Section III-D)
"""
