"""Start poses: choice, validation, parsing, and the one start an episode uses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmexplore.worlds.start import (
    choose_start,
    clearance_map,
    parse_start,
    point_clearance,
    resolve_start,
    validate_start,
)
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World, WorldError


def two_rooms() -> World:
    """A 4 x 3 m room and a separate 2 x 2 m room, at 0.05 m, walls one cell thick."""
    cells = np.full((80, 160), OUT_OF_BOUNDS, dtype=np.uint8)
    cells[0:62, 0:82] = WALL
    cells[1:61, 1:81] = FREE  # 4 x 3 m
    cells[10:52, 100:142] = WALL
    cells[11:51, 101:141] = FREE  # 2 x 2 m
    return World("two_rooms", cells, 0.05, origin=(-1.0, 2.0, 0.0))


def test_clearance_map_is_metric() -> None:
    w = two_rooms()
    clear = clearance_map(w)
    r, c = 30, 40  # middle of the big room: 1.5 m from the nearest wall cell's edge row
    assert clear[r, c] == pytest.approx((30 - 0.5 - 0.5) * 0.05, abs=0.03)
    assert clear[0, 0] == 0 and clear[1, 1] == pytest.approx(0.0, abs=0.03)
    x, y = w.cell_to_world(r, c)
    assert point_clearance(w, x, y, search_m=3.0) == pytest.approx(1.475, abs=1e-6)


def test_choose_start_is_safe_and_in_the_largest_region() -> None:
    w = two_rooms()
    x, y, yaw = choose_start(w, 0.18)
    assert (x, y, yaw) == choose_start(w, 0.18)  # deterministic
    r, c = w.world_to_cell(x, y)
    assert 1 <= r < 61 and 1 <= c < 81  # the big room
    assert point_clearance(w, x, y) >= 0.23
    assert abs(x - (-1.0 + 2.05)) < 0.3 and abs(y - (2.0 + 1.55)) < 0.3  # near its centre
    assert math.isclose(yaw, 0.0) or -math.pi <= yaw <= math.pi


def test_seeded_start() -> None:
    w = two_rooms()
    starts = {choose_start(w, 0.18, seed=s) for s in range(6)}
    assert len(starts) == 6
    assert choose_start(w, 0.18, seed=3) == choose_start(w, 0.18, seed=3)
    for x, y, yaw in starts:
        r, c = w.world_to_cell(x, y)
        assert w.cells[r, c] == FREE and c < 81
        assert point_clearance(w, x, y) >= 0.23 and -math.pi <= yaw <= math.pi


def test_no_room_for_the_robot() -> None:
    cells = np.full((10, 10), WALL, dtype=np.uint8)
    cells[4:6, 1:9] = FREE  # 0.1 m wide
    with pytest.raises(WorldError, match="clearance"):
        choose_start(World("narrow", cells, 0.05), 0.18)


def test_validate_start() -> None:
    w = two_rooms()
    x, y = w.cell_to_world(30, 40)
    assert validate_start(w, x, y, 7.0, 0.18)[2] == pytest.approx(7.0 - 2 * math.pi)
    with pytest.raises(WorldError, match=r"^start pose \(-0\.99, 2\.01\) is inside a wall$"):
        validate_start(w, -0.99, 2.01, 0.0, 0.18)
    with pytest.raises(WorldError, match="out of bounds"):
        validate_start(w, *w.cell_to_world(70, 150), 0.0, 0.18)
    with pytest.raises(
        WorldError, match=r"outside the map of two_rooms: x in \[-1\.00, 7\.00\], y in \[2\.00, 6\.00\] m$"
    ):
        validate_start(w, 100.0, 0.0, 0.0, 0.18)
    with pytest.raises(WorldError, match=r"^start pose \(-1e\+308, 1e\+308\) is outside the map"):
        validate_start(w, -1e308, 1e308, 0.0, 0.18)  # no cell arithmetic, so no overflow
    xn, yn = w.cell_to_world(30, 2)  # 0.05 m from the wall cell's edge... plus half a cell
    with pytest.raises(WorldError, match=r"too close to a wall \(clearance 0\.07 m < robot radius 0\.18 m\)"):
        validate_start(w, xn, yn, 0.0, 0.18)
    with pytest.raises(WorldError, match="finite"):
        validate_start(w, float("nan"), y, 0.0, 0.18)


def test_parse_start() -> None:
    assert parse_start("1.5, -2") == (1.5, -2.0, 0.0)
    assert parse_start("1,2,3.1") == (1.0, 2.0, 3.1)
    for bad in ("abc", "1", "1,2,3,4", "1,nan", "1,inf,0"):
        with pytest.raises(WorldError, match="--start"):
            parse_start(bad)


def test_resolve_start_given_then_the_worlds_then_a_chosen_one() -> None:
    w = two_rooms()
    x, y = w.cell_to_world(30, 40)
    assert resolve_start(w, (x, y, 7.0), 0.18) == (x, y, 7.0)  # checked; the yaw as given
    with pytest.raises(WorldError, match="inside a wall"):
        resolve_start(w, (*w.cell_to_world(0, 0), 0.0), 0.18)
    assert w.start is None
    assert resolve_start(w, None, 0.18) == choose_start(w, 0.18)
    w.start = (x, y, 1.0)
    assert resolve_start(w, None, 0.18) == (x, y, 1.0)
    w.start = w.cell_to_world(1, 1) + (0.0,)  # a stored start that the robot does not fit: said, not asserted
    with pytest.raises(WorldError, match="too close to a wall"):
        resolve_start(w, None, 0.18)


def test_explore_and_the_oracle_start_at_the_same_pose(tmp_path, capsys) -> None:
    import json

    from vlmexplore.commands.main import main

    assert main(["oracle", "--world", "tb3_sandbox", "--seed", "2", "--json"]) == 0
    oracle = json.loads(capsys.readouterr().out)
    assert main(["explore", "--world", "tb3_sandbox", "--seed", "2", "--out", str(tmp_path / "ep"), "--quiet",
                 "--max-distance", "0.5"]) == 0
    explore = json.loads((tmp_path / "ep" / "result.json").read_text())
    assert oracle["start"] == pytest.approx(explore["start"], abs=1e-4)
