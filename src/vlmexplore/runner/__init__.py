"""The runner: one episode from a world, a robot and a method to a folder of results.

- ``episode``: ``run_episode(spec, out_dir)``, used by ``explore``, ``bench`` and the ROS node
- ``record``: ``EpisodeRecorder``, what happened during an episode
- ``registry``: the names users type (``--method``, ``--selector``) mapped to the code that builds them
"""
