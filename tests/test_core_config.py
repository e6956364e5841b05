import pytest

from vlmexplore.core.config import PAPER_OVERRIDES, ConfigError, config_from_dict, make_config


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


def test_yaml_then_set_overrides(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("frontier:\n  max_distance_m: 4\nloop:\n  final_sweep: false\nmethod:\n  nbv: {info_radius: 2.0}\n")
    cfg = make_config("default", f, ["frontier.max_distance_m=5.5", "method.explore_lite.potential_scale=2",
                                     "method.gain_radius_m=1.5", "loop.final_sweep=yes"])
    assert cfg.frontier.max_distance_m == 5.5 and isinstance(cfg.frontier.max_distance_m, float)
    assert cfg.loop.final_sweep is True
    assert cfg.method == {"nbv": {"info_radius": 2.0}, "explore_lite": {"potential_scale": 2}, "gain_radius_m": 1.5}
    again = config_from_dict(cfg.to_dict())
    assert again.to_dict() == cfg.to_dict()


@pytest.mark.parametrize(
    "overrides,needle",
    [
        (["frontier.nope=1"], "unknown config key"),
        (["nosection.x=1"], "unknown config section"),
        (["frontier.max_frontiers=many"], "integer"),
        (["frontier.max_distance_m=nan"], "finite"),
        (["loop.final_sweep=maybe"], "true/false"),
        (["frontier"], "KEY=VALUE"),
    ],
)
def test_bad_overrides_are_clear(overrides, needle):
    with pytest.raises(ConfigError, match=needle):
        make_config("default", None, overrides)


def test_bad_files_and_presets(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        make_config("default", tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("frontier: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        make_config("default", bad)
    with pytest.raises(ConfigError, match="unknown preset"):
        make_config("fast")
