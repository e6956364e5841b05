import math

import numpy as np

from vlmexplore.core.config import NavConfig
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.navigator import Navigator
from vlmexplore.nav.planner import Planner, path_length


class PerfectBase:
    """A MobileBase whose map is the truth; unicycle motion, stops before entering a lethal cell."""

    def __init__(self, data: np.ndarray, res: float, pose: Pose, radius: float = 0.18):
        self.grid = OccupancyGrid(data.astype(np.int8), res)
        self.p = pose
        self.t = 0.0
        self.odo = 0.0
        self.radius = radius
        self.cm = Costmap.build(self.grid, radius, cost_near_wall=0.0)
        self.path = [(pose.x, pose.y)]

    def pose(self):
        return self.p

    def occupancy(self):
        return self.grid

    def map_version(self):
        return 0

    def now(self):
        return self.t

    def odometer(self):
        return self.odo

    def blocked(self, x, y):
        r, c = self.grid.world_to_cell(x, y)
        return self.grid.data[r, c] == 100

    def moved(self):
        """Called after each motion that was not blocked."""

    def drive(self, v, w, duration):
        v = max(-0.28, min(0.28, v))
        w = max(-0.6, min(0.6, w))
        yaw = self.p.yaw + w * duration
        nx = self.p.x + v * duration * math.cos(yaw)
        ny = self.p.y + v * duration * math.sin(yaw)
        self.t += duration
        if self.blocked(nx, ny):
            self.p = Pose(self.p.x, self.p.y, yaw)
            return False
        self.odo += math.hypot(nx - self.p.x, ny - self.p.y)
        self.p = Pose(nx, ny, yaw)
        self.path.append((nx, ny))
        self.moved()
        return True


def _room_with_wall():
    # 6 x 4 m room at 0.05 m, a wall at x = 3 m from y = 0 to 3 m: the way round is at the top.
    d = np.zeros((80, 120), np.int8)
    d[0, :] = d[-1, :] = 100
    d[:, 0] = d[:, -1] = 100
    d[:60, 59:61] = 100
    return d


def test_costmap_inflates_by_robot_radius():
    d = np.zeros((40, 40), np.int8)
    d[:, 20] = 100
    cm = Costmap.build(OccupancyGrid(d, 0.05), 0.18, cost_near_wall=0.0)
    # cells whose centre is within 0.18 m of the wall cell's edge are lethal
    assert not cm.traversable[10, 17] and not cm.traversable[10, 23]
    assert cm.traversable[10, 15] and cm.traversable[10, 25]
    assert not cm.traversable[10, 20]


def test_planner_goes_around_the_wall_and_unknown_is_allowed():
    d = _room_with_wall()
    d[70:79, 90:110] = -1  # unknown patch: plannable (move_base default)
    g = OccupancyGrid(d, 0.05)
    pl = Planner(Costmap.build(g, 0.18, cost_near_wall=0.0))
    goal = pl.cm.nearest_traversable(5.0, 3.7, 0.3)
    assert goal is not None
    path = pl.plan((1.0, 1.0), goal)
    assert path is not None
    assert max(y for _, y in path) > 3.0  # it went over the top of the wall
    L = path_length(path)
    assert 5.0 < L < 6.5  # straight-line bound via the wall top (3, 3.2): 5.03 m
    (Lq,) = pl.path_lengths((1.0, 1.0), [(5.0, 3.7)], snap_m=0.3)
    assert abs(Lq - L) < 0.5
    cm_known = Costmap.build(g, 0.18, allow_unknown=False, cost_near_wall=0.0)
    assert not cm_known.traversable[75, 100]


def test_planner_reports_no_path():
    d = _room_with_wall()
    d[:, 59:61] = 100  # the wall now closes the room
    pl = Planner(Costmap.build(OccupancyGrid(d, 0.05), 0.18))
    goal = pl.cm.nearest_traversable(5.0, 1.0, 0.3)
    assert goal is not None
    assert pl.plan((1.0, 1.0), goal) is None
    assert math.isinf(pl.path_lengths((1.0, 1.0), [(5.0, 1.0)], 0.3)[0])


def test_navigator_reaches_goal_within_limits():
    base = PerfectBase(_room_with_wall(), 0.05, Pose(1.0, 1.0, 0.0))
    res = Navigator(base, NavConfig(), 0.18).go(5.0, 1.0, yaw=math.pi / 2)
    assert res.success and res.reason == "reached"
    assert math.hypot(base.p.x - 5.0, base.p.y - 1.0) <= NavConfig().goal_tolerance_m + 1e-6
    assert abs(((base.p.yaw - math.pi / 2) + math.pi) % (2 * math.pi) - math.pi) < 1e-2
    assert res.distance_m == base.odo and res.distance_m > 5.9  # round the wall: >= 2 x hypot(2, 2.2)
    assert res.duration_s >= res.distance_m / 0.28 - 1e-6  # never faster than the speed limit


def test_navigator_fails_with_reasons():
    d = _room_with_wall()
    d[:, 59:61] = 100
    base = PerfectBase(d, 0.05, Pose(1.0, 1.0, 0.0))
    res = Navigator(base, NavConfig(), 0.18).go(5.0, 1.0)
    assert not res.success and res.reason == "no_path"
    base = PerfectBase(_room_with_wall(), 0.05, Pose(1.0, 1.0, 0.0))
    calls = []

    def monitor():
        calls.append(1)
        return len(calls) > 5

    res = Navigator(base, NavConfig(), 0.18).go(5.0, 1.0, monitor=monitor)
    assert res.reason == "cancelled" and res.distance_m < 0.5
    base = PerfectBase(_room_with_wall(), 0.05, Pose(1.0, 1.0, 0.0))
    res = Navigator(base, NavConfig(goal_timeout_s=5.0), 0.18).go(5.0, 1.0)
    assert res.reason == "timeout" and 5.0 <= res.duration_s <= 5.3


class StuckBase(PerfectBase):
    def drive(self, v, w, duration):  # wheels spin, nothing moves
        self.t += duration
        return True


def test_navigator_no_progress_after_window():
    base = StuckBase(_room_with_wall(), 0.05, Pose(1.0, 1.0, 0.0))
    res = Navigator(base, NavConfig(progress_window_s=60.0), 0.18).go(2.5, 1.0)
    assert res.reason == "no_progress"
    assert 60.0 <= res.duration_s <= 61.0


class LateSightBase(PerfectBase):
    """The map lacks a box that the truth has until the robot is within ``sight_m`` of it (a
    sensor that turns toward furniture late); the motion stops where the robot's disc would
    touch the true box, counting each such bump."""

    def __init__(self, data, res, pose, box, sight_m=0.5):
        super().__init__(data, res, pose)
        self.truth = data.copy()
        r0, r1, c0, c1 = box
        self.truth[r0:r1, c0:c1] = 100
        self.box_xy = ((c0 + c1) / 2 * res, (r0 + r1) / 2 * res)
        self.sight_m = sight_m
        self.version = 0
        self.bumps = 0

    def map_version(self):
        return self.version

    def blocked(self, x, y):
        res = self.grid.resolution
        rows, cols = np.nonzero(self.truth == 100)
        dx = np.maximum(np.abs(x - (cols + 0.5) * res) - res / 2, 0.0)
        dy = np.maximum(np.abs(y - (rows + 0.5) * res) - res / 2, 0.0)
        if np.hypot(dx, dy).min() < self.radius:
            self.bumps += 1
            return True
        return False

    def moved(self):
        if self.version == 0 and math.hypot(self.p.x - self.box_xy[0], self.p.y - self.box_xy[1]) < self.sight_m + 0.1:
            self.grid = OccupancyGrid(self.truth.astype(np.int8), self.grid.resolution)
            self.version = 1


def test_a_box_seen_late_on_the_path_is_driven_round_not_into():
    # a 4 m wide hall; the box on the straight line to the goal appears on the map half a metre
    # ahead of the robot. The path is checked against each new map at once, not at the next
    # periodic check up to two seconds (0.56 m) later
    d = np.zeros((80, 160), np.int8)
    d[0, :] = d[-1, :] = 100
    d[:, 0] = d[:, -1] = 100
    for col in range(50, 66, 3):
        base = LateSightBase(d, 0.05, Pose(1.0, 2.0, 0.0), (36, 44, col, col + 8))
        res = Navigator(base, NavConfig(), 0.18).go(7.0, 2.0)
        assert base.version == 1 and res.success and base.bumps == 0, (col, base.bumps)


def _room_with_narrow_door(door_cells: int):
    # the wall at x = 3 m closes the room but for a door of ``door_cells`` cells at y = 2 m
    d = _room_with_wall()
    d[:, 59:61] = 100
    d[40 - door_cells // 2:40 - door_cells // 2 + door_cells, 59:61] = 0
    return d


def test_only_the_robot_radius_is_lethal_and_the_inflated_margin_is_kept_where_a_plan_can():
    # a 0.45 m door: the 0.36 m robot fits; a robot 2 x 0.05 m wider would not
    g = OccupancyGrid(_room_with_narrow_door(9), 0.05)
    lethal = Planner(Costmap.build(g, 0.18, 0.05))  # the margin lethal: the other room is cut off
    soft = Planner(Costmap.build(g, 0.18, 0.05, inflation_cost=10.0))
    goal = soft.cm.nearest_traversable(5.0, 2.0, 0.3)
    assert goal is not None and soft.cm.comfortable is not None and soft.cm.comfortable[goal]
    assert lethal.plan((1.0, 2.0), goal) is None
    path = soft.plan((1.0, 2.0), goal)
    assert path is not None and 3.9 < path_length(path) < 4.5
    # in the open the plan keeps the margin: no waypoint in the zone away from the door
    zone = soft.cm.traversable & ~soft.cm.comfortable
    away = [(x, y) for x, y in path if abs(x - 3.0) > 0.6]
    assert not any(zone[g.world_to_cell(x, y)] for x, y in away)
    # the path lengths the loop's tests read agree
    assert math.isfinite(soft.path_lengths((1.0, 2.0), [(5.0, 2.0)], 0.3)[0])
    assert math.isinf(lethal.path_lengths((1.0, 2.0), [(5.0, 2.0)], 0.3)[0])


def test_a_goal_beside_a_wall_snaps_out_of_the_margin_but_not_through_the_wall():
    g = OccupancyGrid(_room_with_narrow_door(9), 0.05)
    cm = Costmap.build(g, 0.18, 0.05, inflation_cost=10.0)
    assert cm.comfortable is not None
    # beside the long wall, in its margin: a comfortable cell a few cm farther is taken
    r, c = cm.nearest_traversable(2.8, 1.0, 0.5)
    assert cm.comfortable[r, c] and g.cell_to_world(r, c)[0] < 3.0
    # in the door, where the margin closes it: the goal stays in the door's line (at most a few
    # cells out of its mouth), not beyond the wall beside it
    x, y = g.cell_to_world(*cm.nearest_traversable(3.0, 2.0, 0.5))
    assert abs(y - 2.0) < 0.05 and abs(x - 3.0) < 0.2


def test_the_navigator_drives_through_a_door_only_the_robot_fits():
    d = _room_with_narrow_door(9)
    base = PerfectBase(d, 0.05, Pose(1.0, 2.0, 0.0))
    nav = Navigator(base, NavConfig(inflation_m=0.05, inflation_cost=10.0), 0.18)
    res = nav.go(5.0, 2.0)
    assert res.success, res.reason
    lethal = Navigator(PerfectBase(d, 0.05, Pose(1.0, 2.0, 0.0)), NavConfig(inflation_m=0.05, inflation_cost=1e9), 0.18)
    assert lethal.go(5.0, 2.0).reason == "no_path"
