"""Typed configuration: every parameter, its unit, its valid range, and the paper's value as default.

A :class:`Config` is built from a preset (``default`` or ``paper``), then a YAML file, then
``--set section.key=value`` overrides, and is written next to every result (``config.yaml``,
``result.json``); :func:`config_from_dict` rebuilds it from there.

Every field is declared with its type and, for numbers, its valid range (``num(default, lo, hi)``:
``lo <= value <= hi``; ``zero_ok=True`` also allows 0, meaning "off"). A mode is a ``Literal`` of its
allowed words. Each value is checked when it is set, from a preset, a file or ``--set`` alike, so a
typo or an impossible value is a one-line :class:`ConfigError` (exit 2) before anything runs. The
ranges are generous but bounded, so that no value can make memory or run time unbounded.

Sections: ``sim``, ``frontier``, ``loop``, ``nav``, ``limits``; the selectors' ``vlm``, ``rollout``
and ``gain``; the baseline methods' ``explore_lite``, ``nbv`` and ``tour``.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

from vlmexplore.core.errors import UserError
from vlmexplore.util.coerce import coerce_like
from vlmexplore.util.files import read_text_capped, safe_yaml_load
from vlmexplore.util.text import clip


class ConfigError(UserError):
    """A configuration problem meant for the user (one line)."""


# The modes: each is checked against its words when the config loads.
BlacklistMode = Literal["radius", "grid"]
DistanceTo = Literal["goal", "nearest_point"]
InvalidReplyRule = Literal["fallback", "blacklist_all"]
BacktrackOrder = Literal["euclidean", "path"]
BacktrackTo = Literal["decision_point", "sweep"]
RolloutBase = Literal["nearest", "random", "gain"]
TourSolver = Literal["elkai", "greedy"]
RetryErrors = Literal["transient", "all"]
EmptyReply = Literal["invalid", "retry"]
OnError = Literal["fallback", "stop"]
ReplyParser = Literal["forgiving", "strict"]
VlmCheck = Literal["auto", "models", "vision", "off"]
MapOrientation = Literal["north_up", "code"]
MapScale = Literal["fit", "native"]
Preset = Literal["default", "paper"]

PRESETS: tuple[str, ...] = get_args(Preset)
CONFIG_FILE_MAX_BYTES = 1_000_000  # a config file with every key is a few kB
MAX_TEXT_CHARS = 4096  # the longest text value (a URL, a path, a model name)
DOCS = "docs/PARAMETERS.md"


@dataclass(frozen=True)
class Range:
    """Valid values of a number field: ``lo <= value <= hi``, or exactly 0 when ``zero_ok``."""

    lo: float
    hi: float
    zero_ok: bool = False

    def __contains__(self, value: float) -> bool:
        return (self.zero_ok and value == 0) or self.lo <= value <= self.hi

    def __str__(self) -> str:
        text = f"between {self.lo:g} and {self.hi:g}"
        return f"0 or {text}" if self.zero_ok else text


N = TypeVar("N", int, float)


def num(default: N, lo: float, hi: float, *, zero_ok: bool = False) -> N:
    """A number field with its default and its valid range (see :class:`Range`)."""
    out: N = field(default=default, metadata={"range": Range(lo, hi, zero_ok)})
    return out


@dataclass
class SimConfig:
    """The simulated robot and its senses."""

    robot_radius_m: float = num(0.18, 0.01, 2.0)  # the paper's robot (Habitat agent radius)
    max_speed_mps: float = num(0.28, 0.01, 10.0)  # the paper's runner: robot_speed
    max_yaw_rate_rps: float = num(0.6, 0.01, 10.0)  # rad/s, in-place turn rate limit
    control_dt_s: float = num(0.1, 0.01, 1.0)  # control period of the path follower (simulated seconds)
    camera_hfov_deg: float = num(90.0, 10.0, 150.0)  # Habitat's default horizontal field of view
    depth_range_m: float = num(10.0, 0.5, 30.0)  # depth camera / laser scan maximum range
    depth_min_range_m: float = num(0.05, 0.0, 5.0)
    grid_cell_m: float = num(0.05, 0.01, 1.0, zero_ok=True)  # maps finer than this are resampled to it (RTAB-Map Grid/CellSize default); 0 = never
    map_range_m: float = num(5.0, 0.0, 100.0)  # the mapper uses returns up to this range (RTAB-Map Grid/RangeMax default); 0 = all
    scan_beams: int = num(160, 1, 4096)  # columns of the depth image turned into ranges
    range_noise_std_m: float = num(0.0, 0.0, 1.0)  # Gaussian range noise from the seeded RNG (0 = none)
    # A sensing step (depth scan + map update + coverage update) every ... metres or ... radians.
    # RTAB-Map adds a node (and updates its grid) at 1 Hz by default: every 0.28 m or 0.6 rad at
    # the paper's speeds; we sense more often than that.
    sense_every_m: float = num(0.2, 0.01, 5.0)
    sense_every_rad: float = num(0.3491, 0.01, 3.1416)  # 20 degrees
    rgb_width_px: int = num(640, 16, 4096)
    rgb_height_px: int = num(480, 16, 4096)
    camera_height_m: float = num(0.88, 0.0, 10.0)  # eye height for the RGB render
    wall_height_m: float = num(2.5, 0.1, 20.0)
    log_odds_hit: float = num(0.85, 0.01, 10.0)  # added on a beam end (occupied)
    log_odds_miss: float = num(-0.4, -10.0, -0.01)  # added on cells a beam passes (free)
    log_odds_min: float = num(-2.0, -100.0, -0.01)
    log_odds_max: float = num(3.5, 0.01, 100.0)
    log_odds_occupied: float = num(0.6, -100.0, 100.0)  # above: occupied (100)
    log_odds_free: float = num(-0.3, -100.0, 100.0)  # below: free (0); between: unknown (-1)
    coverage_radius_m: float = num(5.0, 0.5, 30.0)  # the paper's privileged fog of war
    coverage_fov_deg: float = num(360.0, 1.0, 360.0)  # 360 (the paper's main setting) or 90
    coverage_log_every_m: float = num(0.5, 0.01, 1000.0)  # one coverage.csv row per ... metres (the paper's log)
    trajectory_log_every_m: float = num(0.05, 0.005, 10.0)
    render_range_m: float = num(30.0, 1.0, 1000.0)  # RGB render: walls farther than this are not drawn (fog)
    render_fog_m: float = num(12.0, 0.1, 1000.0)  # RGB render: fog distance scale (colour fades as exp(-d / fog))
    # RGB render, what the camera shows (sim/render.py, worlds/scene.py):
    render_dark_brightness: float = num(0.3, 0.0, 1.0)  # unlit rooms: this share of the lit brightness near the robot (a headlight)
    render_clutter_max_area_m2: float = num(0.04, 0.0, 10.0)  # maps: occupied blobs up to this area (chair, table legs) are low objects
    render_clutter_height_m: float = num(0.7, 0.05, 5.0)  # their height (a table top)
    render_door_min_width_m: float = num(0.7, 0.1, 5.0)  # maps: openings this wide to ...
    render_door_max_width_m: float = num(1.2, 0.1, 5.0)  # ... this wide through a wall get a door frame and lintel


@dataclass
class FrontierConfig:
    """Frontier detection and filtering (paper Section III-B)."""

    min_contour_points: int = num(20, 0, 100000)  # contours with this many points or fewer are dropped (code: > 20)
    max_distance_m: float = num(3.0, 0.1, 1000.0)  # only frontiers whose goal lies within this radius of the robot
    max_frontiers: int = num(5, 1, 100)  # at most this many, nearest first
    snap_goal: bool = True  # move the moment centroid onto the nearest frontier point
    min_new_area_m2: float = num(1.0, 0.0, 1000.0, zero_ok=True)  # skip frontiers whose goal sees less unknown than this (0 = off; paper: off)
    new_area_range_m: float = num(5.0, 0.5, 30.0)  # sensor range of that estimate (the mapper's range)
    retarget_blacklisted: bool = True  # a long frontier whose goal is blacklisted gets a new goal on its points outside the blacklist (paper: the frontier is lost)
    drop_zero_area: bool = False  # drop contours of zero moment area, i.e. one-cell-thick lines (paper code: true)
    distance_to: DistanceTo = "goal"  # the radius test and order measure to the "goal" (paper) or the frontier's "nearest_point"
    max_path_m: float = num(3.0, 0.0, 1000.0, zero_ok=True)  # a frontier within the radius is a candidate only when its path is no longer than this (0 = off; paper: off, Euclidean only)


@dataclass
class LoopConfig:
    """The exploration loop (paper Section III-A, III-D)."""

    scan_turns: int = num(9, 0, 360)  # a 360-degree scan is nine turns ...
    scan_step_deg: float = num(40.0, 1.0, 360.0)  # ... of 40 degrees
    scan_on_goal: bool = True  # scan again on reaching each goal
    blacklist_radius_m: float = num(0.5, 0.0, 100.0)  # frontiers whose goal lies within this of a blacklisted point are ignored
    blacklist_mode: BlacklistMode = "radius"  # "radius" (the paper's text) or "grid" (its code: 0.15 m key match)
    backtrack_check_radius_m: float = num(3.0, 0.1, 1000.0)  # a decision point is dead when no frontier lies within this
    final_sweep: bool = True  # when the DP list empties, look for frontiers anywhere (paper code: disabled)
    final_sweep_radius_m: float = num(60.0, 0.1, 10000.0)
    face_frontier_yaw: bool = True  # goal yaw facing the unknown side (paper code: fitLine normal)
    rescan_min_move_m: float = num(0.25, 0.0, 100.0)  # scan again only after moving more than this since the last scan (code: every iteration)
    dp_merge_radius_m: float = num(0.3, 0.0, 100.0)  # no new decision point within this of an existing one; also "standing on it"
    max_consecutive_failures: int = num(25, 1, 100000)  # "stuck" after this many navigation failures in a row
    backtrack_to: BacktrackTo = "sweep"  # with no frontier near: back to a "decision_point" (paper), or straight to the final "sweep"'s nearest frontiers by path
    backtrack_order: BacktrackOrder = "euclidean"  # decision points nearest first by "euclidean" distance (paper) or "path" length
    backtrack_pop_picked: bool = False  # remove a decision point from the list when it is picked (paper code: true)
    backtrack_via_graph: bool = False  # arrive with the yaw of the visited-vertex graph's last edge (paper code: true)
    stop_when_worthless: bool = True  # stop driving to a frontier goal once it can reveal less than frontier.min_new_area_m2 (its unknown was seen on the way; paper: drives on)
    sweep_min_area_per_m: float = num(0.25, 0.0, 100.0, zero_ok=True)  # a far frontier is worth the drive when it can reveal this many m^2 per metre of path (0 = always; needs frontier.min_new_area_m2 > 0)
    sweep_worth_share: float = num(0.01, 0.0, 1.0, zero_ok=True)  # ... but always when it can reveal at least this share of the free area mapped so far (0 = off)
    sweep_leftovers: bool = True  # when no far frontier is worth the drive, still drive to the nearest ones (last, so nothing is left behind); false: the episode ends
    sweep_candidates: int = num(5, 1, 100)  # the final sweep offers its k nearest (by path) frontiers; 2+ = a decision for the selector


@dataclass
class NavConfig:
    """Global planner and path follower (move_base stand-in)."""

    inflation_m: float = num(0.05, 0.0, 2.0)  # extra clearance added to the robot radius when planning (one 5 cm cell) ...
    inflation_cost: float = num(10.0, 0.0, 1e9, zero_ok=True)  # ... where a plan can: a cell nearer costs this much more; only the radius is lethal (1e9: the margin is lethal too)
    allow_unknown: bool = True  # plan through unknown cells (move_base default)
    goal_tolerance_m: float = num(0.25, 0.01, 10.0)
    goal_snap_m: float = num(0.5, 0.0, 10.0)  # a goal on a blocked cell moves to the nearest traversable cell within this
    lookahead_m: float = num(0.35, 0.01, 10.0)
    replan_period_s: float = num(2.0, 0.05, 3600.0)  # check the remaining path against the updated map this often
    progress_window_s: float = num(60.0, 0.1, 100000.0)  # fail "no_progress" when ...
    progress_min_m: float = num(0.1, 0.0, 100.0)  # ... the robot moved less than this in the window (paper code)
    goal_timeout_s: float = num(300.0, 1.0, 1000000.0)  # fail "timeout" after this long on one goal (paper code)
    max_replans: int = num(50, 0, 100000)
    cost_near_wall: float = num(2.0, 0.0, 1000.0)  # extra cost factor within 2 x radius of an obstacle (keeps paths central)


@dataclass
class LimitsConfig:
    """No episode runs forever."""

    max_distance_m: float = num(2000.0, 0.1, 1000000.0)
    max_sim_time_s: float = num(20000.0, 1.0, 100000000.0)
    max_wall_time_s: float = num(1800.0, 1.0, 1000000.0)
    max_decisions: int = num(2000, 1, 10000000)
    stall_s: float = num(900.0, 0.0, 100000000.0)  # "stuck" when coverage grew by less than 0.1% in this much robot time; 0 = off
    explored_coverage: float = num(0.995, 0.0, 1.0, zero_ok=True)  # simulation: a "stuck" episode that saw this share of the navigable area ends "explored" (0 = off)
    max_iterations: int = num(5000, 1, 100000000)


@dataclass
class VlmConfig:
    """VLM selection (paper Section III-C)."""

    provider: str = "gemini"
    model: str = ""  # empty: the provider's default
    base_url: str = ""  # http:// or https:// only
    timeout_s: float = num(60.0, 0.1, 3600.0)  # total deadline of one request: connecting, sending and every byte of the reply
    decision_timeout_s: float = num(300.0, 1.0, 86400.0)  # total for one decision: every attempt, retry delay and corrective turn
    max_attempts: int = num(4, 1, 100)  # requests per question, the first included (paper code: 3)
    retry_delay_s: float = num(2.0, 0.0, 600.0)  # wait before the first retry (paper code: 5 s) ...
    retry_backoff: float = num(2.0, 1.0, 10.0)  # ... times this for each further retry (paper code: 1, a fixed delay)
    retry_delay_max_s: float = num(30.0, 0.0, 3600.0)  # longest wait; a Retry-After beyond it gives up at once
    retry_errors: RetryErrors = "transient"  # retry "transient" faults (timeout, network, 5xx, 429) or "all" (paper code)
    retry_new_chat: bool = False  # a retry opens a new chat holding only this turn (paper code: true)
    empty_reply: EmptyReply = "invalid"  # an empty reply is an "invalid" answer, or an error to "retry" (paper code)
    on_error: OnError = "fallback"  # a question that fails for good: "fallback" selector, or "stop" the episode
    temperature: float | None = num(0.0, 0.0, 2.0)  # None: not sent, the SDK's default applies (paper code)
    max_output_tokens: int = num(256, 1, 1000000)  # the answer: a number and a short reason
    thinking_tokens: int = num(8192, 0, 1000000)  # added to the cap for models that think inside it (Gemini 2.5, OpenAI's own API)
    max_reply_bytes: int = num(1000000, 1000, 1000000000)  # a reply (or a stream) past this many bytes is a bad reply, its body dropped
    stream: bool = True  # OpenAI-compatible: stream the reply, so a request cut at its deadline stops the server's generation
    max_chat_tokens: int = num(0, 1000, 100000000, zero_ok=True)  # estimated tokens a request may hold; older turns are dropped past it (0: no bound)
    send_images: bool = True  # false: each decision's text without its images (a text-only model: plumbing checks, a blind baseline)
    check: VlmCheck = "auto"  # before the episode: "models" (server, key, model), "vision" (and that the model reads an image), "off"; "auto": vision with a base_url, else models
    prompt: str = "paper_code"  # a shipped prompt ("paper_code": the code's rules, paraphrased; "paper_text") or a file path
    parser: ReplyParser = "forgiving"  # "forgiving" (number dressed in markup, prefix words) or "strict": int(first line)
    keep_images_turns: int = num(3, 0, 1000)  # older turns keep their text, drop their images
    corrective_turn: bool = True  # one corrective turn on an invalid reply (paper: no)
    fallback: str = "nearest"  # geometric selector used when the VLM fails
    invalid_reply_rule: InvalidReplyRule = "fallback"  # "fallback" (ours) or "blacklist_all" (paper code)
    map_image_px: int = num(768, 64, 4096)  # longest side of the annotated map sent
    frontier_image_px: int = num(512, 16, 4096, zero_ok=True)  # longest side of each frontier image sent; 0 = as captured (640 x 480)
    record: bool = True
    replay_file: str = ""  # replay provider: an episode folder (or its vlm/exchanges.jsonl)
    report_outcomes: bool = True  # tell the chat how the previous choice ended (paper: no)
    skip_forced: bool = True  # no call when only one frontier is offered (the paper's rule)
    # The map sent to the model (draw/annotate.py).
    map_orientation: MapOrientation = "north_up"  # "north_up" (+y up) or "code": the paper code's flip, a 180-degree turn
    map_scale: MapScale = "fit"  # "fit": longest side map_image_px, 20 px digits; "native": 1 px per cell, 0.4 font (code)
    map_native_scale: int = num(1, 1, 8)  # "native": the finished picture enlarged this many times, the same marks
    map_show_memory: bool = False  # draw decision-point rings and blacklist crosses (the paper's model had none)


@dataclass
class RolloutConfig:
    """The ``rollout`` reference selector (privileged, simulation only)."""

    base: RolloutBase = "nearest"  # the base selector that continues each fork: nearest, random or gain
    target_coverage: float = num(0.99, 0.01, 1.0)  # each fork runs until coverage reaches this ...
    horizon_m: float = num(0.0, 0.0, 1000000.0)  # ... or it has driven this far (0 = no cap) or its episode ends


@dataclass
class GainConfig:
    """The ``gain`` selector: unknown area per metre of path (``--set gain.radius_m=...``)."""

    radius_m: float = num(2.0, 0.05, 50.0)  # unknown area counted within this of a frontier's goal
    min_distance_m: float = num(0.5, 0.01, 100.0)  # path lengths are floored at this (no division by zero)


@dataclass
class ExploreLiteConfig:
    """The ``explore_lite`` baseline (hrnr/m-explore, the values of its ``explore.launch``)."""

    planner_frequency: float = num(0.33, 0.01, 20.0)  # Hz (explore.launch; code default 1.0)
    progress_timeout: float = num(30.0, 0.1, 100000.0)  # s
    no_progress_timeout_s: float = num(60.0, 0.0, 1000000.0)  # departure: blacklist the goals pursued this long with no map growth and no approach; 0 = off
    no_growth_stop_s: float = num(600.0, 0.0, 1000000.0)  # departure: stop (no_frontiers, goals given up) when the map has not grown for this long, however the robot moved; 0 = off
    timeout_retries: int = num(2, 0, 1000, zero_ok=True)  # departure: when every frontier is blacklisted, the progress timeout's goals get another chance this many times (if the map grew since); 0 = the original's stop
    potential_scale: float = num(3.0, 0.0, 1000000.0)  # explore.launch (code default 1e-3)
    gain_scale: float = num(1.0, 0.0, 1000000.0)
    min_frontier_size: float = num(0.75, 0.0, 1000.0)  # m (explore.launch)
    blacklist_tolerance_cells: int = num(5, 0, 10000)  # |dx|, |dy| < this many cells
    double_resolution_quirk: bool = True  # cost uses min_distance (m) * resolution, as the code does
    centroid_quirk: bool = True  # centroid = sum of all cells but the initial / size, as the code does
    inscribed_clearance: bool = False  # True: cells within the robot radius of an obstacle are not FREE (explore_costmap.launch's costmap); False: the SLAM map, as explore.launch
    initial_scan: bool = True  # one 360-degree spin at the start, as every method here does (not in the original)
    goal_yaw: bool = False  # the original sends orientation w=1 (yaw 0); False: let the follower keep its heading
    centroid_onto_frontier: bool = True  # a centroid off its frontier (curved frontiers) is moved to the frontier cell nearest it; False: the original's centroid


@dataclass
class NbvConfig:
    """The ``nbv`` baseline (rrt_exploration's OpenCV detector, filter and assigner)."""

    info_radius: float = num(1.0, 0.05, 20.0)  # m
    info_multiplier: float = num(3.0, 0.0, 1000000.0)
    hysteresis_radius: float = num(3.0, 0.0, 1000.0)  # m
    hysteresis_gain: float = num(2.0, 0.0, 1000000.0)
    bandwidth: float = num(0.3, 0.01, 100.0)  # m, filter.py MeanShift bandwidth
    min_gain_m2: float = num(0.2, 0.0, 1000000.0)  # filter.py: drop a centre whose IG at info_radius * 0.5 is below this
    use_clearing_threshold: bool = True  # drop centres within the robot radius of an obstacle (costmap > 70)
    obstacle_thickness_px: int = num(5, 1, 100)  # getfrontier.py: drawContours(o, ..., 5)
    merge_thickness_px: int = num(2, 1, 100)  # getfrontier.py: drawContours(frontier, ..., 2)
    snap_points: bool = False  # departure when true: move each contour centroid onto its contour
    discount: bool = True  # assigner.py discount() of the unknown shared with the assigned point
    reassign_period_s: float = num(1.0, 0.05, 3600.0)  # s between assigner rounds while driving (original: 100 Hz + 0.5 s delay)
    switch_tolerance_m: float = num(0.3, 0.0, 100.0)  # a winner this close to the current goal is the same goal
    blacklist_radius_m: float = num(0.5, 0.0, 100.0)  # departure: forget points near reached / failed goals
    rrt_detectors: bool = True  # the global and local RRT detectors run beside the OpenCV one, as single.launch runs them
    rrt_global_eta: float = num(15.0, 0.05, 1000.0)  # m, single.launch Geta
    rrt_local_eta: float = num(1.0, 0.05, 1000.0)  # m, single.launch eta
    rrt_iterations_per_s: float = num(100.0, 1.0, 100000.0)  # RRT iterations per second of robot time, each detector (rate 100 Hz)
    keep_points: bool = True  # filter.py keeps its clustered points between rounds; False: each round sees only new detections
    idle_timeout_s: float = num(30.0, 0.0, 1000000.0)  # with no point left, wait this long (detectors sampling) before stopping
    no_progress_timeout_s: float = num(60.0, 0.0, 1000000.0)  # departure: blacklist the targets pursued this long with no map growth and no approach; 0 = off
    no_growth_stop_s: float = num(600.0, 0.0, 1000000.0)  # departure: stop (no_frontiers, points given up) when the map has not grown for this long, however the robot moved; 0 = off
    initial_scan: bool = True


@dataclass
class TourConfig:
    """The ``tour`` baseline (a FUEL / TARE-style global frontier tour)."""

    cluster_size_m: float = num(2.0, 0.1, 10.0)  # FUEL cluster_size_xy: split clusters wider than this
    cluster_min_m: float = num(0.4, 0.0, 100.0)  # drop clusters with fewer than this / resolution cells
    ring_min_m: float = num(1.0, 0.0, 10.0)  # viewpoints on rings from this ...
    ring_max_m: float = num(2.0, 0.05, 10.0)  # ... to this distance around a cluster's mean
    rings: int = num(3, 1, 10)
    ring_step_deg: float = num(15.0, 5.0, 360.0)
    min_visible_cells: int = num(10, 1, 100000)  # FUEL: 15 voxels; capped at half the cluster for small clusters
    view_range_m: float = num(4.0, 0.1, 30.0)  # counted visibility range (below the depth camera's range)
    fallback_viewpoint: bool = True  # a cluster with no ring viewpoint gets its nearest reachable cell
    view_unknown_side: bool = True  # a viewpoint sees a frontier cell when its line of sight reaches two cells into the cell's unknown side (false: the cell itself)
    replan_period_s: float = num(1.0, 0.05, 3600.0)  # how often the target cluster is checked while driving
    replan_fraction: float = num(0.5, 0.01, 1.0)  # re-plan once this fraction of the target cluster is no longer frontier
    replan_min_m: float = num(0.0, 0.01, 100.0, zero_ok=True)  # ... but not before the robot has driven this far since the last plan (0 = at the next check); a blocked viewpoint re-plans at once
    replan_view_cells: int = num(10, 1, 100000, zero_ok=True)  # ... nor while the target viewpoint still sees this many frontier cells (0 = off: re-plan)
    replan_view_radius_m: float = num(1.0, 0.01, 100.0, zero_ok=True)  # ... counting only frontier cells this near the target cluster's mean (0 = anywhere in view)
    robot_path_cell_m: float = num(0.2, 0.01, 5.0, zero_ok=True)  # cell size of the grid the robot-to-viewpoint path costs are computed on (0 = the map's own cells)
    path_cell_m: float = num(0.2, 0.01, 5.0)  # cell size of the grid the pairwise path costs are computed on (0.2 m is the coarsest at which a one-cell wall inflated by the robot radius still parts two coarse cells)
    solver: TourSolver = "elkai"  # "elkai" (LKH) or "greedy" (nearest neighbour + 2-opt)
    elkai_runs: int = num(5, 1, 1000)
    initial_scan: bool = True


@dataclass
class Config:
    """Every section; ``to_dict()`` is what config.yaml and result.json hold."""

    preset: str = "default"
    sim: SimConfig = field(default_factory=SimConfig)
    frontier: FrontierConfig = field(default_factory=FrontierConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    nav: NavConfig = field(default_factory=NavConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    vlm: VlmConfig = field(default_factory=VlmConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    gain: GainConfig = field(default_factory=GainConfig)
    explore_lite: ExploreLiteConfig = field(default_factory=ExploreLiteConfig)
    nbv: NbvConfig = field(default_factory=NbvConfig)
    tour: TourConfig = field(default_factory=TourConfig)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# Each departure of ``default`` from the paper, as (section.key, paper value). docs/PARAMETERS.md
# explains them; the benchmark measures them.
PAPER_OVERRIDES: dict[str, Any] = {
    "frontier.min_new_area_m2": 0.0,  # every frontier counts, however little it can reveal
    "loop.sweep_min_area_per_m": 0.0,
    "loop.sweep_worth_share": 0.0,
    "loop.sweep_leftovers": False,  # the code has no sweep at all
    "frontier.max_path_m": 0.0,  # the code's filter is the Euclidean radius alone
    "loop.backtrack_to": "decision_point",  # the code backtracks to the nearest decision point
    "loop.stop_when_worthless": False,  # and drives every goal to its end
    "frontier.retarget_blacklisted": False,  # the code drops a frontier whose midpoint is blacklisted
    "frontier.drop_zero_area": True,  # the code's midpoint is None for a zero-area contour: dropped
    "frontier.snap_goal": False,  # the code's goal and distance are the contour's moment centroid
    "vlm.report_outcomes": False,  # the code sends no note of how a choice turned out
    "loop.blacklist_mode": "grid",
    "loop.final_sweep": False,
    "loop.backtrack_pop_picked": True,  # the code pops the decision point it backtracks to
    "loop.backtrack_via_graph": True,  # and drives there over the graph of visited vertices
    "vlm.corrective_turn": False,
    "vlm.invalid_reply_rule": "blacklist_all",
    "vlm.keep_images_turns": 0,  # 0 = keep every image (the paper's unbounded chat)
    "vlm.parser": "strict",  # int(first line)
    "vlm.max_attempts": 3,  # safe_send: 3 attempts ...
    "vlm.retry_delay_s": 5.0,  # ... 5 s apart
    "vlm.retry_backoff": 1.0,
    "vlm.retry_errors": "all",  # any exception, a refusal or an empty reply included, is retried
    "vlm.retry_new_chat": True,  # each retry starts a new chat: the history is lost
    "vlm.empty_reply": "retry",
    "vlm.on_error": "stop",  # the exception left after the retries ended the run
    "vlm.temperature": None,  # no temperature sent
    "vlm.frontier_image_px": 0,  # the camera's frames as captured
    "vlm.map_orientation": "code",  # cv2.flip(img, 1) of a row-0-lowest-y array: the map turned 180 degrees
    "vlm.map_scale": "native",  # one pixel per map cell, cv2 font scale 0.4
}


# ----------------------------------------------------------------------------------- the fields


@dataclass(frozen=True)
class FieldSpec:
    """What a config field accepts: its type (bool, int, float, str or a Literal) and range."""

    name: str
    hint: Any
    default: Any
    range: Range | None


def _section_types() -> dict[str, type[Any]]:
    hints = get_type_hints(Config)
    return {f.name: hints[f.name] for f in dataclasses.fields(Config) if dataclasses.is_dataclass(hints[f.name])}


SECTIONS: dict[str, type[Any]] = _section_types()
METHOD_SECTIONS = ("explore_lite", "nbv", "tour")  # the baselines' own parameters


_FIELDS: dict[type[Any], dict[str, FieldSpec]] = {}


def fields_of(section_type: type[Any]) -> dict[str, FieldSpec]:
    """The fields of a section dataclass, by name."""
    if section_type not in _FIELDS:
        hints = get_type_hints(section_type)
        out = {}
        for f in dataclasses.fields(section_type):
            default = f.default if f.default is not dataclasses.MISSING else None
            out[f.name] = FieldSpec(f.name, hints[f.name], default, f.metadata.get("range"))
        _FIELDS[section_type] = out
    return _FIELDS[section_type]


def all_keys() -> list[str]:
    """Every ``section.name`` key, in declaration order."""
    return [f"{s}.{n}" for s, t in SECTIONS.items() for n in fields_of(t)]


class _Mismatch(Exception):
    pass


def _expected(hint: Any, value: Any) -> str:
    if hint is bool:
        return "true or false"
    if hint is int:
        return "an integer"
    if isinstance(value, float) or (isinstance(value, str) and value.strip().lower().lstrip("+-")
                                    in ("nan", "inf", "infinity", ".nan", ".inf")):
        return "a finite number"
    return "a number"


def convert(key: str, spec: FieldSpec, value: Any) -> Any:
    """``value`` (text from ``--set`` or a YAML value) as field ``spec`` wants it, or ConfigError."""
    hint = spec.hint
    if get_origin(hint) in (Union, types.UnionType) and type(None) in get_args(hint):
        if value is None or (isinstance(value, str) and value.strip().lower() in ("", "none", "null", "~")):
            return None
        inner = next(a for a in get_args(hint) if a is not type(None))
        return convert(key, dataclasses.replace(spec, hint=inner), value)
    if get_origin(hint) is Literal:
        allowed = [str(a) for a in get_args(hint)]
        word = value.strip() if isinstance(value, str) else value
        if isinstance(word, str) and word in allowed:
            return word
        near = difflib.get_close_matches(word, allowed, n=1, cutoff=0.5) if isinstance(word, str) else []
        hint_text = f"; did you mean {near[0]!r}?" if near else ""
        raise ConfigError(f"{key}: {clip(value)} is not allowed; choose one of "
                          f"{', '.join(repr(a) for a in allowed)}{hint_text}")
    if hint is str:
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise ConfigError(f"{key}: expected text, got {clip(value)}")
        text = value if isinstance(value, str) else str(value)
        if len(text) > MAX_TEXT_CHARS:
            raise ConfigError(f"{key}: text of {len(text)} characters; the limit is {MAX_TEXT_CHARS}")
        return text
    if hint in (bool, int, float):
        try:
            out = coerce_like(value, spec.default, key, error=_Mismatch)
        except (_Mismatch, OverflowError, TypeError, ValueError):
            raise ConfigError(f"{key}: expected {_expected(hint, value)}, got {clip(value)}") from None
        if spec.range is not None and out not in spec.range:
            raise ConfigError(f"{key} must be {spec.range}, got {clip(out)}")
        return out
    return coerce_like(value, spec.default, key, error=ConfigError)


# ----------------------------------------------------------------------------------- messages


def _quoted(keys: list[str]) -> str:
    q = [repr(k) for k in keys]
    return q[0] if len(q) == 1 else ", ".join(q[:-1]) + " or " + q[-1]


def _unknown_key(section: str, name: str, key: str) -> ConfigError:
    names = list(fields_of(SECTIONS[section]))
    elsewhere = [f"{s}.{name}" for s in SECTIONS if s != section and name in fields_of(SECTIONS[s])]
    near = [f"{section}.{n}" for n in difflib.get_close_matches(name, names, n=3, cutoff=0.6)]
    guesses = (elsewhere + near)[:3]
    if guesses:
        hint = f"; did you mean {_quoted(guesses)}?"
    elif len(names) <= 16:
        hint = f"; {section} has {', '.join(names)}"
    else:
        hint = ""
    return ConfigError(f"unknown config key {clip(key)}{hint} (every key is listed in {DOCS})")


def _unknown_section(section: str, key: str) -> ConfigError:
    near = difflib.get_close_matches(section, list(SECTIONS), n=3, cutoff=0.6)
    hint = f"did you mean {_quoted(near)}?" if near else f"the sections are {', '.join(SECTIONS)}"
    return ConfigError(f"unknown config section {clip(section)} in {clip(key)}; {hint} (see {DOCS})")


def _no_section(key: str) -> ConfigError:
    name = key.strip()
    owners = [f"{s}.{name}" for s in SECTIONS if name in fields_of(SECTIONS[s])]
    if not owners:
        owners = difflib.get_close_matches(name, all_keys(), n=3, cutoff=0.6)
    hint = f"; did you mean {_quoted(owners[:3])}?" if owners else f" (see {DOCS})"
    return ConfigError(f"config key must look like section.name, got {clip(key)}{hint}")


# ----------------------------------------------------------------------------------- setting values


def _as_mapping(value: Any, key: str) -> dict[str, Any]:
    if isinstance(value, str):
        value = safe_yaml_load(value, f"--set {clip(key)}", error=ConfigError)
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ConfigError(f"{clip(key)} expects a mapping such as {{name: value}}, got {clip(value)}")
    return value


def set_value(cfg: Config, key: str, value: Any) -> None:
    """Set ``section.name`` on ``cfg``, converted and range-checked (text is read as the field's type).

    ``section`` alone takes a mapping of names to values."""
    key = key.strip()
    parts = key.split(".")
    if len(parts) == 1 and parts[0] in SECTIONS:
        for name, v in _as_mapping(value, key).items():
            set_value(cfg, f"{key}.{name}", v)
        return
    if len(parts) == 1:
        raise _no_section(key)
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"config key must look like section.name, got {clip(key)}")
    section, name = parts
    if section not in SECTIONS:
        raise _unknown_section(section, key)
    specs = fields_of(SECTIONS[section])
    if name not in specs:
        raise _unknown_key(section, name, key)
    setattr(getattr(cfg, section), name, convert(key, specs[name], value))


def check_config(cfg: Config) -> None:
    """Every field in its range, and the rules between fields (ConfigError otherwise)."""
    if cfg.preset not in PRESETS:
        raise ConfigError(f"unknown preset {clip(cfg.preset)}; choose from {', '.join(PRESETS)}")
    for section, section_type in SECTIONS.items():
        obj = getattr(cfg, section)
        for name, spec in fields_of(section_type).items():
            convert(f"{section}.{name}", spec, getattr(obj, name))
    s = cfg.sim
    if not s.depth_min_range_m < s.depth_range_m:
        raise ConfigError(f"sim.depth_min_range_m ({s.depth_min_range_m:g}) must be below "
                          f"sim.depth_range_m ({s.depth_range_m:g})")
    if not s.log_odds_min < s.log_odds_free <= s.log_odds_occupied < s.log_odds_max:
        raise ConfigError("the log-odds must be ordered sim.log_odds_min < log_odds_free <= log_odds_occupied "
                          f"< log_odds_max, got {s.log_odds_min:g}, {s.log_odds_free:g}, "
                          f"{s.log_odds_occupied:g}, {s.log_odds_max:g}")
    if not cfg.tour.ring_min_m <= cfg.tour.ring_max_m:
        raise ConfigError(f"tour.ring_min_m ({cfg.tour.ring_min_m:g}) must not exceed "
                          f"tour.ring_max_m ({cfg.tour.ring_max_m:g})")


def _apply_mapping(cfg: Config, data: dict[str, Any], where: str) -> None:
    """A YAML document of sections (a run's own ``config.yaml`` too: its ``config`` entry is used)."""
    if isinstance(data.get("config"), dict) and "world" in data:
        data = data["config"]
    for section, values in data.items():
        if section == "preset":
            continue  # the preset is chosen by --preset; a file's values all apply on top of it
        try:
            if not isinstance(section, str) or section not in SECTIONS:
                raise _unknown_section(str(section), str(section))
            if not isinstance(values, dict):
                raise ConfigError(f"section {section!r} must be a mapping of names to values, got {clip(values)}")
            for name, value in values.items():
                set_value(cfg, f"{section}.{name}", value)
        except ConfigError as exc:
            raise ConfigError(f"{exc} (in {where})") from None


def make_config(
    preset: str = "default",
    config_file: str | Path | None = None,
    overrides: list[str] | None = None,
) -> Config:
    """Preset, then YAML file, then ``KEY=VALUE`` overrides; every value checked (ConfigError)."""
    if preset not in PRESETS:
        near = difflib.get_close_matches(str(preset), PRESETS, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise ConfigError(f"unknown preset {clip(preset)}; choose from {', '.join(PRESETS)}{hint}")
    cfg = Config(preset=preset)
    if preset == "paper":
        for k, v in PAPER_OVERRIDES.items():
            set_value(cfg, k, v)
    if config_file:
        where = f"config file {clip(str(config_file), 100)}"
        text = read_text_capped(config_file, CONFIG_FILE_MAX_BYTES, "config file", error=ConfigError)
        data = safe_yaml_load(text, where, error=ConfigError)
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(f"{where} must hold a mapping of sections (such as 'frontier:'), got {clip(data)}")
        _apply_mapping(cfg, data, where)
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"--set expects KEY=VALUE, got {clip(item)}")
        key, value = item.split("=", 1)
        set_value(cfg, key.strip(), value.strip())
    check_config(cfg)
    return cfg


def config_from_dict(data: dict[str, Any]) -> Config:
    """Rebuild a Config from ``Config.to_dict()`` output (``result.json``'s ``config``), every value
    checked. Names that older versions wrote and this one no longer has are skipped."""
    preset = data.get("preset", "default")
    cfg = Config(preset=preset if preset in PRESETS else "default")
    for section, section_type in SECTIONS.items():
        values = data.get(section) or {}
        if not isinstance(values, dict):
            raise ConfigError(f"config section {section!r} must be a mapping, got {clip(values)}")
        specs = fields_of(section_type)
        for name, value in values.items():
            if name in specs:
                setattr(getattr(cfg, section), name, convert(f"{section}.{name}", specs[name], value))
    check_config(cfg)
    return cfg


# The sections whose values shape an episode's decisions (what a decision set's costs depend on);
# the VLM's and the baselines' sections do not, nor the camera's rendering (``sim.render_*``,
# ``sim.rgb_*``): images are rendered again on load.
LOOP_SECTIONS = ("sim", "frontier", "loop", "nav", "limits", "rollout")
RENDER_PREFIXES = ("render_", "rgb_")


def loop_config_hash(cfg: Config | dict[str, Any]) -> str:
    """A short SHA-256 of the loop configuration (:data:`LOOP_SECTIONS` without the rendering
    keys, canonical JSON): two configs with the same hash explore alike."""
    data = cfg.to_dict() if isinstance(cfg, Config) else cfg
    loop = {k: data.get(k) for k in LOOP_SECTIONS}
    sim = loop.get("sim")
    if isinstance(sim, dict):
        loop["sim"] = {k: v for k, v in sim.items() if not k.startswith(RENDER_PREFIXES)}
    return hashlib.sha256(json.dumps(loop, sort_keys=True, default=str).encode()).hexdigest()[:16]
