"""Typed configuration: every parameter, its unit, and the paper's value as default.

A :class:`Config` is built from a preset (``default`` or ``paper``), then a YAML file, then
``--set section.key=value`` overrides, and is written next to every result.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from vlmexplore.core.errors import UserError
from vlmexplore.util.coerce import coerce_like


class ConfigError(UserError):
    """A configuration problem meant for the user (one line)."""


@dataclass
class SimConfig:
    """The simulated robot and its senses."""

    robot_radius_m: float = 0.18  # the paper's robot (Habitat agent radius)
    max_speed_mps: float = 0.28  # the paper's runner: robot_speed
    max_yaw_rate_rps: float = 0.6  # rad/s, in-place turn rate limit
    control_dt_s: float = 0.1  # control period of the path follower (simulated seconds)
    camera_hfov_deg: float = 90.0  # Habitat's default horizontal field of view
    depth_range_m: float = 10.0  # depth camera / laser scan maximum range
    depth_min_range_m: float = 0.05
    grid_cell_m: float = 0.05  # maps finer than this are resampled to it (RTAB-Map Grid/CellSize default); 0 = never
    map_range_m: float = 5.0  # the mapper uses returns up to this range (RTAB-Map Grid/RangeMax default); 0 = all
    scan_beams: int = 160  # columns of the depth image turned into ranges
    range_noise_std_m: float = 0.0  # Gaussian range noise from the seeded RNG (0 = none)
    # A sensing step (depth scan + map update + coverage update) every ... metres or ... radians.
    # RTAB-Map adds a node (and updates its grid) at 1 Hz by default: every 0.28 m or 0.6 rad at
    # the paper's speeds; we sense more often than that.
    sense_every_m: float = 0.2
    sense_every_rad: float = 0.3491  # 20 degrees
    rgb_width_px: int = 640
    rgb_height_px: int = 480
    camera_height_m: float = 0.88  # eye height for the RGB render
    wall_height_m: float = 2.5
    log_odds_hit: float = 0.85  # added on a beam end (occupied)
    log_odds_miss: float = -0.4  # added on cells a beam passes (free)
    log_odds_min: float = -2.0
    log_odds_max: float = 3.5
    log_odds_occupied: float = 0.6  # above: occupied (100)
    log_odds_free: float = -0.3  # below: free (0); between: unknown (-1)
    coverage_radius_m: float = 5.0  # the paper's privileged fog of war
    coverage_fov_deg: float = 360.0  # 360 (the paper's main setting) or 90
    coverage_log_every_m: float = 0.5  # one coverage.csv row per ... metres (the paper's log)
    trajectory_log_every_m: float = 0.05
    render_range_m: float = 30.0  # RGB render: walls farther than this are not drawn (fog)
    render_fog_m: float = 12.0  # RGB render: fog distance scale (colour fades as exp(-d / fog))


@dataclass
class FrontierConfig:
    """Frontier detection and filtering (paper Section III-B)."""

    min_contour_points: int = 20  # contours with this many points or fewer are dropped (code: > 20)
    max_distance_m: float = 3.0  # only frontiers whose goal lies within this radius of the robot
    max_frontiers: int = 5  # at most this many, nearest first
    snap_goal: bool = True  # move the moment centroid onto the nearest frontier point
    distance_to: str = "goal"  # the radius test and order measure to the "goal" (paper) or the frontier's "nearest_point"


@dataclass
class LoopConfig:
    """The exploration loop (paper Section III-A, III-D)."""

    scan_turns: int = 9  # a 360-degree scan is nine turns ...
    scan_step_deg: float = 40.0  # ... of 40 degrees
    scan_on_goal: bool = True  # scan again on reaching each goal
    blacklist_radius_m: float = 0.5  # frontiers whose goal lies within this of a blacklisted point are ignored
    blacklist_mode: str = "radius"  # "radius" (the paper's text) or "grid" (its code: 0.15 m key match)
    backtrack_check_radius_m: float = 3.0  # a decision point is dead when no frontier lies within this
    final_sweep: bool = True  # when the DP list empties, look for frontiers anywhere (paper code: disabled)
    final_sweep_radius_m: float = 60.0
    face_frontier_yaw: bool = True  # goal yaw facing the unknown side (paper code: fitLine normal)
    rescan_min_move_m: float = 0.25  # scan again only after moving more than this since the last scan (code: every iteration)
    dp_merge_radius_m: float = 0.3  # no new decision point within this of an existing one; also "standing on it"
    max_consecutive_failures: int = 25  # "stuck" after this many navigation failures in a row


@dataclass
class NavConfig:
    """Global planner and path follower (move_base stand-in)."""

    inflation_m: float = 0.05  # extra clearance added to the robot radius when planning (one 5 cm cell)
    allow_unknown: bool = True  # plan through unknown cells (move_base default)
    goal_tolerance_m: float = 0.25
    goal_snap_m: float = 0.5  # a goal on a blocked cell moves to the nearest traversable cell within this
    lookahead_m: float = 0.35
    replan_period_s: float = 2.0  # check the remaining path against the updated map this often
    progress_window_s: float = 60.0  # fail "no_progress" when ...
    progress_min_m: float = 0.1  # ... the robot moved less than this in the window (paper code)
    goal_timeout_s: float = 300.0  # fail "timeout" after this long on one goal (paper code)
    max_replans: int = 50
    cost_near_wall: float = 2.0  # extra cost factor within 2 x radius of an obstacle (keeps paths central)


@dataclass
class LimitsConfig:
    """No episode runs forever."""

    max_distance_m: float = 2000.0
    max_sim_time_s: float = 20000.0
    max_wall_time_s: float = 1800.0
    max_decisions: int = 2000
    stall_s: float = 900.0  # "stuck" when coverage grew by less than 0.1% in this much robot time; 0 = off
    max_iterations: int = 5000


@dataclass
class VlmConfig:
    """VLM selection (paper Section III-C)."""

    provider: str = "gemini"
    model: str = ""  # empty: the provider's default
    base_url: str = ""
    timeout_s: float = 60.0
    max_retries: int = 3
    backoff_s: float = 2.0
    backoff_max_s: float = 30.0
    temperature: float = 0.0
    max_output_tokens: int = 8192  # includes thinking tokens (gemini-2.5-pro thinks before answering)
    prompt_file: str = ""  # empty: the paper's prompt shipped with the package
    keep_images_turns: int = 3  # older turns keep their text, drop their images
    corrective_turn: bool = True  # one corrective turn on an invalid reply (paper: no)
    fallback: str = "nearest"  # geometric selector used when the VLM fails
    invalid_reply_rule: str = "fallback"  # "fallback" (ours) or "blacklist_all" (paper code)
    map_image_px: int = 768  # longest side of the annotated map sent
    frontier_image_px: int = 512
    record: bool = True
    replay_file: str = ""  # replay provider: an episode folder (or its vlm/exchanges.jsonl)
    report_outcomes: bool = True  # tell the chat how the previous choice ended (paper: no)
    skip_forced: bool = True  # no call when only one frontier is offered (the paper's rule)


@dataclass
class Config:
    preset: str = "default"
    sim: SimConfig = field(default_factory=SimConfig)
    frontier: FrontierConfig = field(default_factory=FrontierConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    nav: NavConfig = field(default_factory=NavConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    vlm: VlmConfig = field(default_factory=VlmConfig)
    method: dict[str, Any] = field(default_factory=dict)  # method-specific parameters (baselines)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# Each departure of ``default`` from the paper, as (section.key, paper value). docs/PARAMETERS.md
# explains them; the benchmark measures them.
PAPER_OVERRIDES: dict[str, Any] = {
    "frontier.snap_goal": False,  # the code's goal and distance are the contour's moment centroid
    "vlm.report_outcomes": False,  # the code sends no note of how a choice turned out
    "loop.blacklist_mode": "grid",
    "loop.final_sweep": False,
    "vlm.corrective_turn": False,
    "vlm.invalid_reply_rule": "blacklist_all",
    "vlm.keep_images_turns": 0,  # 0 = keep every image (the paper's unbounded chat)
}

PRESETS = ("default", "paper")


def set_value(cfg: Config, key: str, value: Any) -> None:
    """Set ``section.key`` (or ``method.key``) on ``cfg``; strings are coerced to the field's type."""
    parts = key.split(".")
    if parts[0] == "method" and len(parts) >= 2 and all(parts):
        # method.KEY=V, or method.METHOD.KEY=V for one method's own parameters.
        target = cfg.method
        for name in parts[1:-1]:
            nxt = target.setdefault(name, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"{key}: method.{name} is not a mapping")
            target = nxt
        target[parts[-1]] = yaml.safe_load(value) if isinstance(value, str) else value
        return
    if len(parts) != 2:
        raise ConfigError(f"config key must look like section.name, got {key!r}")
    section, name = parts
    if section not in ("sim", "frontier", "loop", "nav", "limits", "vlm"):
        raise ConfigError(f"unknown config section {section!r} in {key!r}")
    obj = getattr(cfg, section)
    if not hasattr(obj, name):
        raise ConfigError(f"unknown config key {key!r}")
    like = getattr(obj, name)
    if isinstance(value, str) and not isinstance(like, str):
        value = coerce_like(value, like, error=ConfigError)
    elif isinstance(like, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    elif type(value) is not type(like) and not (isinstance(like, float) and isinstance(value, float)):
        raise ConfigError(f"{key}: expected {type(like).__name__}, got {value!r}")
    setattr(obj, name, value)


def make_config(
    preset: str = "default",
    config_file: str | Path | None = None,
    overrides: list[str] | None = None,
) -> Config:
    """Preset, then YAML file, then ``KEY=VALUE`` overrides."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; choose from {', '.join(PRESETS)}")
    cfg = Config(preset=preset)
    if preset == "paper":
        for k, v in PAPER_OVERRIDES.items():
            set_value(cfg, k, v)
    if config_file:
        path = Path(config_file)
        try:
            data = yaml.safe_load(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"config file not found: {path}") from None
        except yaml.YAMLError as exc:
            raise ConfigError(f"config file {path} is not valid YAML: {str(exc).splitlines()[0]}") from None
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(f"config file {path} must hold a mapping of sections")
        data.pop("preset", None)
        for section, values in data.items():
            if section == "method" and isinstance(values, dict):
                cfg.method.update(values)
                continue
            if not isinstance(values, dict):
                raise ConfigError(f"config file {path}: section {section!r} must be a mapping")
            for name, value in values.items():
                set_value(cfg, f"{section}.{name}", value)
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        set_value(cfg, key.strip(), value.strip())
    return cfg


def config_from_dict(data: dict[str, Any]) -> Config:
    """Rebuild a Config from ``Config.to_dict()`` output (for replays and reports)."""
    cfg = Config(preset=str(data.get("preset", "default")))
    for section in ("sim", "frontier", "loop", "nav", "limits", "vlm"):
        for name, value in (data.get(section) or {}).items():
            if hasattr(getattr(cfg, section), name):
                setattr(getattr(cfg, section), name, value)
    cfg.method.update(data.get("method") or {})
    return cfg
