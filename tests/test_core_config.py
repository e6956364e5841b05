"""Configuration: presets, YAML and --set, typed sections, ranges, modes and messages that say how to fix."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from typing import Literal, get_args, get_origin

import pytest

from vlmexplore.core.config import (
    PAPER_OVERRIDES,
    SECTIONS,
    Config,
    ConfigError,
    ExploreLiteConfig,
    NbvConfig,
    TourConfig,
    all_keys,
    check_config,
    config_from_dict,
    fields_of,
    make_config,
)


def test_defaults_are_the_papers_values():
    cfg = make_config()
    assert cfg.frontier.min_contour_points == 20
    assert cfg.frontier.max_distance_m == 3.0 and cfg.frontier.max_frontiers == 5
    assert cfg.loop.scan_turns == 9 and cfg.loop.scan_step_deg == 40.0
    assert cfg.sim.coverage_radius_m == 5.0 and cfg.sim.coverage_fov_deg == 360.0
    assert cfg.sim.robot_radius_m == 0.18 and cfg.sim.max_speed_mps == 0.28
    assert cfg.nav.progress_window_s == 60.0 and cfg.nav.progress_min_m == 0.1 and cfg.nav.goal_timeout_s == 300.0


def test_paper_preset_applies_every_override():
    cfg = make_config("paper")
    for key, value in PAPER_OVERRIDES.items():
        section, name = key.split(".")
        assert getattr(getattr(cfg, section), name) == value
    assert make_config("default").loop.final_sweep is True


def test_method_and_selector_parameters_are_typed_sections():
    cfg = make_config()
    assert cfg.explore_lite == ExploreLiteConfig() and cfg.explore_lite.planner_frequency == 0.33
    assert cfg.nbv == NbvConfig() and cfg.nbv.info_radius == 1.0
    assert cfg.tour == TourConfig() and cfg.tour.solver == "elkai"
    assert cfg.gain.radius_m == 2.0 and cfg.gain.min_distance_m == 0.5
    assert not hasattr(cfg, "method")
    d = cfg.to_dict()
    assert d["explore_lite"]["potential_scale"] == 3.0 and d["gain"]["radius_m"] == 2.0 and "method" not in d


def test_yaml_then_set_overrides(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("frontier:\n  max_distance_m: 4\nloop:\n  final_sweep: false\nnbv: {info_radius: 2.0}\n"
                 "tour:\n  solver: greedy\n")
    cfg = make_config("default", f, ["frontier.max_distance_m=5.5", "explore_lite.potential_scale=2",
                                     "gain.radius_m=1.5", "loop.final_sweep=yes"])
    assert cfg.frontier.max_distance_m == 5.5 and isinstance(cfg.frontier.max_distance_m, float)
    assert cfg.loop.final_sweep is True
    assert cfg.nbv.info_radius == 2.0 and cfg.tour.solver == "greedy"
    assert cfg.explore_lite.potential_scale == 2.0 and isinstance(cfg.explore_lite.potential_scale, float)
    assert cfg.gain.radius_m == 1.5


@pytest.mark.parametrize(
    "override,section,name,value",
    [
        ("explore_lite.potential_scale=2", "explore_lite", "potential_scale", 2.0),
        ("explore_lite={goal_yaw: true}", "explore_lite", "goal_yaw", True),
        ("gain={radius_m: 0.5}", "gain", "radius_m", 0.5),
    ],
)
def test_a_section_takes_a_key_or_a_mapping(override, section, name, value):
    cfg = make_config("default", None, [override])
    assert getattr(getattr(cfg, section), name) == value


def test_there_is_no_method_section(tmp_path):
    with pytest.raises(ConfigError, match="unknown config section 'method'"):
        make_config("default", None, ["method.initial_scan=false"])
    f = tmp_path / "old.yaml"
    f.write_text("method:\n  nbv: {info_radius: 2.0}\n")
    with pytest.raises(ConfigError, match="unknown config section 'method'"):
        make_config("default", f)


def test_config_round_trips_through_dict_and_json():
    cfg = make_config("paper", None, ["tour.solver=greedy", "gain.radius_m=1.5", "vlm.temperature=none"])
    again = config_from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg and again.to_dict() == cfg.to_dict()


def test_config_from_dict_reads_older_results():
    old = Config().to_dict()
    old["loop"]["a_parameter_since_removed"] = True
    old["explore_lite"]["a_key_since_removed"] = 1
    old["explore_lite"]["potential_scale"] = 2
    cfg = config_from_dict(old)
    assert cfg.explore_lite.potential_scale == 2.0 and cfg.loop == Config().loop
    bad = Config().to_dict()
    bad["loop"]["blacklist_mode"] = "gird"
    with pytest.raises(ConfigError, match="blacklist_mode"):
        config_from_dict(bad)


def test_a_runs_config_yaml_can_be_passed_back(tmp_path):
    cfg = make_config("paper", None, ["frontier.max_frontiers=3"])
    import yaml

    f = tmp_path / "config.yaml"
    f.write_text(yaml.safe_dump({"world": "office", "method": "frontier", "preset": "paper", "config": cfg.to_dict()}))
    assert make_config("paper", f) == cfg


# --------------------------------------------------------------------------- declarations


def test_every_field_declares_a_checked_type_and_numbers_a_range():
    for section, section_type in SECTIONS.items():
        for name, spec in fields_of(section_type).items():
            hint = spec.hint
            args = [a for a in get_args(hint) if a is not type(None)]
            base = args[0] if get_origin(hint) is not Literal and args else hint
            assert base in (bool, int, float, str) or get_origin(base) is Literal, f"{section}.{name}: {hint}"
            if base in (int, float):
                assert spec.range is not None, f"{section}.{name} has no range"
                assert spec.default in spec.range, f"{section}.{name}: default outside its range"
            if get_origin(base) is Literal:
                assert spec.default in get_args(base), f"{section}.{name}: default not an allowed word"


def test_presets_and_defaults_pass_every_check():
    for preset in ("default", "paper"):
        check_config(make_config(preset))
    check_config(Config())


def test_every_key_is_unique_and_spelled_section_dot_name():
    keys = all_keys()
    assert len(keys) == len(set(keys))
    assert {"sim.robot_radius_m", "explore_lite.planner_frequency", "gain.radius_m", "tour.solver"} <= set(keys)


# --------------------------------------------------------------------------- bad values

HOSTILE = [
    "sim.robot_radius_m=-1",
    "sim.robot_radius_m=1e308",
    "sim.grid_cell_m=-1",
    "sim.grid_cell_m=0.001",
    "frontier.max_frontiers=-1",
    "frontier.max_frontiers=0",
    "limits.max_decisions=-1",
    "nav.goal_tolerance_m=-5",
    "sim.max_speed_mps=0",
    "sim.depth_range_m=0",
    "sim.coverage_log_every_m=0",
    "vlm.map_image_px=100000",
    "loop.scan_turns=100000000",
    "sim.control_dt_s=0",
    "sim.scan_beams=0",
    "sim.camera_hfov_deg=0",
    "sim.camera_hfov_deg=180",
    "sim.coverage_radius_m=1e6",
    "frontier.distance_to=bogus",
    "loop.blacklist_mode=gird",
    "vlm.invalid_reply_rule=ignore",
    "tour.solver=lkh",
    "sim.max_speed_mps=nan",
    "sim.max_speed_mps=.nan",
    "sim.max_speed_mps=inf",
    "sim.max_speed_mps=-inf",
    "limits.max_distance_m=1e400",
    "frontier.max_frontiers=2.5",
    "frontier.max_frontiers=" + "9" * 5000,
    "loop.final_sweep=maybe",
    "explore_lite.planner_frequency=0",
    "nbv.bandwidth=0",
    "tour.ring_step_deg=0",
    "tour.replan_fraction=2",
    "gain.radius_m=0",
    "vlm.model=" + "x" * 5000,
    "sim.depth_min_range_m=4.9",  # with depth_range_m below it
]


@pytest.mark.parametrize("override", HOSTILE, ids=lambda s: s[:40])
def test_hostile_values_are_one_short_line(override):
    extra = ["sim.depth_range_m=1"] if override.startswith("sim.depth_min_range_m") else []
    with pytest.raises(ConfigError) as info:
        make_config("default", None, [override, *extra])
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 300, msg
    assert override.split("=")[0].split(".")[1] in msg  # names the key


@pytest.mark.parametrize(
    "override,needles",
    [
        ("loop.blacklist_mode=gird", ["'radius'", "'grid'", "did you mean 'grid'"]),
        ("frontier.distance_to=bogus", ["'goal'", "'nearest_point'"]),
        ("frontier.max_distance_m=abc", ["frontier.max_distance_m", "a number", "'abc'"]),
        ("frontier.max_frontiers=many", ["frontier.max_frontiers", "an integer"]),
        ("frontier.max_distance_m=nan", ["finite"]),
        ("loop.final_sweep=maybe", ["true or false"]),
        ("sim.robot_radius_m=-1", ["between 0.01 and 2", "-1"]),
        ("sim.grid_cell_m=0.001", ["0 or between 0.01 and 1"]),
        ("frontier.nope=1", ["unknown config key 'frontier.nope'", "max_frontiers", "docs/PARAMETERS.md"]),
        ("frontier.max_frontier=3", ["did you mean 'frontier.max_frontiers'"]),
        ("frontier.robot_radius_m=0.2", ["did you mean 'sim.robot_radius_m'"]),
        ("fronteir.max_frontiers=3", ["unknown config section 'fronteir'", "did you mean 'frontier'"]),
        ("nosection.x=1", ["unknown config section", "explore_lite", "docs/PARAMETERS.md"]),
        ("robot_radius_m=0.2", ["section.name", "did you mean 'sim.robot_radius_m'"]),
        ("explore_lite={no_such: 1}", ["explore_lite.no_such"]),
        ("frontier", ["KEY=VALUE"]),
    ],
)
def test_messages_say_how_to_fix(override, needles):
    with pytest.raises(ConfigError) as info:
        make_config("default", None, [override])
    for needle in needles:
        assert needle in str(info.value), str(info.value)


def test_long_values_are_never_echoed_whole():
    long = "z" * 100_000
    for override in (f"frontier.max_distance_m={long}", f"loop.blacklist_mode={long}", f"frontier.{long}=1",
                     f"{long}.x=1", f"method.{long}=1"):
        with pytest.raises(ConfigError) as info:
            make_config("default", None, [override])
        assert len(str(info.value)) < 400


def test_unknown_preset_suggests():
    with pytest.raises(ConfigError, match="did you mean 'paper'"):
        make_config("papr")


# --------------------------------------------------------------------------- --config files


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        make_config("default", tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("frontier: [1, 2\n")
    with pytest.raises(ConfigError, match=r"not valid YAML.*line 2"):
        make_config("default", bad)
    with pytest.raises(ConfigError, match="unknown preset"):
        make_config("fast")


def _hostile_file(tmp_path, kind):
    import os

    p = tmp_path / f"{kind}.yaml"
    if kind == "folder":
        p.mkdir()
    elif kind == "latin1":
        p.write_bytes("frontier:\n  max_frontiers: 3 # d\xe9j\xe0\n".encode("latin-1"))
    elif kind == "binary":
        p.write_bytes(b"\x00\xff\xfe" * 100)
    elif kind == "huge":
        p.write_text("# padding\n" * 200_000)
    elif kind == "dev_zero":
        os.symlink("/dev/zero", p)
    elif kind == "fifo":
        os.mkfifo(p)
    elif kind == "alias_bomb":
        lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
        prev = "a"
        for name in "bcdefghi":
            lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
            prev = name
        lines.append("frontier: {max_distance_m: *i}")
        p.write_text("\n".join(lines) + "\n")
    elif kind == "small_bomb_in_a_value":
        p.write_text('x: &x ["' + "y" * 500 + '"]\nfrontier:\n  max_distance_m: [*x, *x, *x, *x, *x, *x]\n')
    elif kind == "recursive":
        p.write_text("frontier: &a {max_frontiers: *a}\n")
    elif kind == "deep":
        p.write_text("frontier: " + "[" * 5000 + "]" * 5000 + "\n")
    elif kind == "nan":
        p.write_text("frontier:\n  max_distance_m: .nan\n")
    elif kind == "inf":
        p.write_text("sim:\n  max_speed_mps: -.inf\n")
    elif kind == "not_a_mapping":
        p.write_text("- frontier\n- loop\n")
    elif kind == "section_not_a_mapping":
        p.write_text("frontier: 3\n")
    elif kind == "python_tag":
        p.write_text("frontier: !!python/object/apply:os.system ['true']\n")
    elif kind == "unknown_section":
        p.write_text("fronteir:\n  max_frontiers: 3\n")
    elif kind == "huge_int":
        p.write_text("frontier:\n  max_frontiers: " + "9" * 5000 + "\n")
    return p


HOSTILE_FILES = ["folder", "latin1", "binary", "huge", "dev_zero", "fifo", "alias_bomb", "small_bomb_in_a_value",
                 "recursive", "deep", "nan", "inf", "not_a_mapping", "section_not_a_mapping", "python_tag",
                 "unknown_section", "huge_int"]


@pytest.mark.parametrize("kind", HOSTILE_FILES)
def test_hostile_config_files_are_one_short_line(tmp_path, kind):
    import threading

    path = _hostile_file(tmp_path, kind)
    outcome: dict[str, BaseException | None] = {}

    def load() -> None:
        try:
            make_config("default", path)
            outcome["error"] = None
        except BaseException as exc:  # noqa: BLE001 - handed to the test thread
            outcome["error"] = exc

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(60)  # a hang guard, not a speed check: a blocked read never returns
    assert not worker.is_alive(), f"{kind}: reading the config file did not return"
    exc = outcome["error"]
    assert isinstance(exc, ConfigError), f"{kind}: {exc!r}"
    msg = str(exc)
    assert "\n" not in msg and len(msg) < 300, msg
    assert "config file" in msg


def test_config_file_messages_name_the_problem(tmp_path):
    expect = {"folder": "folder", "latin1": "not UTF-8", "huge": "limit", "dev_zero": "not a regular file",
              "fifo": "not a regular file", "alias_bomb": "aliases", "recursive": "recursive", "nan": "finite",
              "not_a_mapping": "mapping of sections", "unknown_section": "did you mean 'frontier'"}
    for kind, needle in expect.items():
        with pytest.raises(ConfigError) as info:
            make_config("default", _make(tmp_path, kind))
        assert needle in str(info.value), (kind, str(info.value))


def _make(tmp_path, kind):
    folder = tmp_path / kind
    folder.mkdir()
    return _hostile_file(folder, kind)


# --------------------------------------------------------------------------- memory and ports


def test_blacklist_refuses_an_unknown_mode():
    from vlmexplore.core.memory import Blacklist

    assert Blacklist(0.5, "grid").mode == "grid"
    with pytest.raises(ValueError, match="radius"):
        Blacklist(0.5, "gird")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="radius_m"):
        Blacklist(float("nan"), "radius")


def test_nav_result_refuses_an_unknown_reason():
    from vlmexplore.core.ports import NAV_REASONS, NavResult

    assert "reached" in NAV_REASONS and NavResult(True, "reached").success
    with pytest.raises(ValueError, match="no_path"):
        NavResult(False, "lost")  # type: ignore[arg-type]


# --------------------------------------------------------------------------- the command line


@pytest.mark.parametrize(
    "override",
    ["loop.blacklist_mode=gird", "sim.coverage_radius_m=1e6", "frontier.nope=1", "frontier.max_distance_m=abc",
     "sim.control_dt_s=0", "vlm.map_image_px=100000", "explore_lite.planner_frequency=0"],
)
def test_cli_refuses_bad_set_with_one_line_and_exit_2(override, tmp_path, capsys):
    from vlmexplore.commands.main import main

    out = tmp_path / "run"
    code = main(["explore", "--world", "office", "--out", str(out), "--quiet", "--set", override])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("vlmexplore: error: ") and "Traceback" not in err, err
    assert not (out / "result.json").exists()


@pytest.mark.parametrize("kind", ["folder", "fifo", "alias_bomb", "nan"])
def test_cli_refuses_bad_config_file_with_one_line_and_exit_2(kind, tmp_path, capsys):
    from vlmexplore.commands.main import main

    code = main(["explore", "--world", "office", "--out", str(tmp_path / "run"), "--quiet",
                 "--config", str(_hostile_file(tmp_path, kind))])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err


def test_the_installed_command_exits_2_on_a_typo(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "vlmexplore.commands.main", "explore", "--world", "office", "--out",
         str(tmp_path / "run"), "--set", "loop.blacklist_mode=gird"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert "'radius', 'grid'" in proc.stderr


def test_config_dataclasses_are_plain_dataclasses():
    # a Config built in code (no file, no --set) can still be checked; a bad value set in code is caught
    cfg = Config()
    cfg.sim.scan_beams = 0
    with pytest.raises(ConfigError, match="sim.scan_beams"):
        check_config(cfg)
    assert dataclasses.is_dataclass(cfg.tour)
