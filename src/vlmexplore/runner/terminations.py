"""Every way an episode can end: the ``termination`` of result.json, and what each one means.

This table is the one list: the simulator's runner, the ROS node, the methods and the selectors
end episodes only with these names (docs/evaluation.md, "Terminations", says the same to users).
"""

from __future__ import annotations

COMPLETE = "complete"
FRONTIERS_LEFT = "frontiers_left"
NO_FRONTIERS = "no_frontiers"
MAX_DISTANCE = "max_distance"
MAX_TIME = "max_time"
MAX_DECISIONS = "max_decisions"
STUCK = "stuck"
EXPLORED = "explored"
VLM_ERROR = "vlm_error"
REJECTED = "rejected"
INTERRUPTED = "interrupted"
ERROR = "error"

MEANINGS: dict[str, str] = {
    COMPLETE: "the paper's loop stopped by its own rule: no frontier and no decision point left (with "
    "loop.final_sweep: none left that the sweep found reachable, and, without loop.sweep_leftovers, worth the drive)",
    FRONTIERS_LEFT: "the paper's loop stopped by its own rule with frontiers left on the map that it never "
    "drove toward: none within frontier.max_distance_m of the robot or of a live decision point, and no "
    "final sweep (the paper preset); result.json's frontiers_left counts them",
    NO_FRONTIERS: "a baseline method stopped by its own rule: it found no goal left to explore on its own map, "
    "none at all or every one given up (blacklisted after a failed drive, or by its progress watch)",
    MAX_DISTANCE: "the robot drove limits.max_distance_m",
    MAX_TIME: "limits.max_sim_time_s of robot time, or limits.max_wall_time_s of wall time, ran out",
    MAX_DECISIONS: "the method made limits.max_decisions decisions",
    STUCK: "no progress: coverage (on ROS: the known free area) did not grow within limits.stall_s of "
    "robot time, or the method gave up (repeated navigation failures with frontiers left)",
    EXPLORED: "simulation only: an episode that would end stuck had seen at least limits.explored_coverage of "
    "the navigable area: nothing was left to see, though the method had not stopped on its own (it kept "
    "driving to goals that reveal nothing)",
    VLM_ERROR: "the VLM failed and the run was asked to stop on a VLM error (--vlm-on-error stop)",
    REJECTED: "ROS only: move_base rejected every goal sent, so the robot never moved",
    INTERRUPTED: "Ctrl-C (or ROS shutting down); everything done so far is kept",
    ERROR: "an unexpected error ended the episode; result.json has it under 'error'",
}

TERMINATIONS: tuple[str, ...] = tuple(MEANINGS)

# The episode ended on its own (or at a limit): the run succeeded even if coverage is low.
FINISHED = frozenset({COMPLETE, FRONTIERS_LEFT, NO_FRONTIERS, EXPLORED, MAX_DISTANCE, MAX_TIME, MAX_DECISIONS})


def judged_termination(termination: str, coverage: float, explored_coverage: float) -> str:
    """In simulation, where coverage is known: ``stuck`` with nothing left to see is ``explored``."""
    if termination == STUCK and explored_coverage > 0 and coverage >= explored_coverage:
        return EXPLORED
    return termination


def method_termination(termination: str, method: str) -> str:
    """The termination to record for what a method returned.

    Baselines (every method but the paper's loop, ``frontier``) say ``complete`` when their own stop
    rule fires; that is recorded as ``no_frontiers`` so that ``complete`` keeps the paper's meaning.
    """
    if termination == COMPLETE and method != "frontier":
        return NO_FRONTIERS
    return termination
