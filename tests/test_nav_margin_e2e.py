"""Whole episodes on the two places that shaped the planner's margin and the follower's climb out:
a flat whose rooms lie behind an opening only the robot's own radius fits, and a table's legs
beside a wall corner that a robot squeezing past could not get out of."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlmexplore.runner.episode import EpisodeSpec, run_episode


@pytest.mark.parametrize(("zone_cost", "reached"), [("10", True), ("1e9", False)])
def test_rooms_behind_an_opening_the_robot_barely_fits_are_explored(tmp_path: Path, zone_cost: str,
                                                                    reached: bool) -> None:
    # generated apartment 1100027: 37 % of the flat lies behind a 0.36-0.48 m opening; with the
    # margin lethal the planner never passes it and the loop ends `complete` at 63 %
    res = run_episode(EpisodeSpec(world="generated:apartment:1100027:25x10",
                                  overrides=[f"nav.inflation_cost={zone_cost}"]), tmp_path / "ep")
    assert res["termination"] == "complete"
    assert (res["coverage"] >= 0.995) is reached, res["coverage"]


def test_a_robot_among_table_legs_climbs_out_instead_of_bumping(tmp_path: Path) -> None:
    # aws_small_house from the random start of seed 2: the robot squeezes between a table's legs
    # and a wall corner; without the climb out it bumped 744 times there and ended at 92.7 %
    res = run_episode(EpisodeSpec(world="aws_small_house", seed=2, random_start=True), tmp_path / "ep")
    assert res["collisions"] == 0 and res["coverage"] >= 0.99, (res["collisions"], res["coverage"])
