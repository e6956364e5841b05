"""Small helpers, each with one home: the rest of the package imports them from here.

- ``angles``: ``wrap_angle``
- ``atomic``: ``atomic_write`` (temp file in the same folder, then rename)
- ``jsonsafe``: ``jsonable``, values made fit for JSON and YAML (NaN/inf to null, NumPy to Python)
- ``coerce``: ``coerce_like``, a typed value from text (``--set``, YAML, ROS parameters)
- ``loader``: ``load_attr`` / ``load_named``, objects named by ``"package.module:attr"``
- ``files``: ``read_text_capped`` / ``check_regular_file`` (size cap, file type checked before opening)
  and ``safe_yaml_load`` (no alias bombs), with one-line errors
- ``text``: ``clip``, a value shown in a message, never whole
- ``stats``: ``mean_ci`` / ``median_ci`` / ``share_ci`` / ``paired_difference`` /
  ``decisions_needed`` (SciPy's bootstrap, permutation test and Wilson interval) and
  ``penalize_failures``, the one rule for runs that never reach their target

Nothing here imports another part of the package: every other package may import util.
"""
