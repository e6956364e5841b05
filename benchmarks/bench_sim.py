"""Speed of the simulator: one sensing step, a 640 x 480 render, a 360-degree spin.

    python benchmarks/bench_sim.py [--repeat N] [--world NAME]

Prints medians (milliseconds) of the NumPy code and of the compiled kernels (numba, see
``util/jit.py``), measured one after the other on the same robot, with the project's speed
targets next to them: each figure is the lowest
of five block medians, so that other work on a shared machine inflates it less. The world is a
25 x 25 m office at 0.05 m (``generated:office:1:25x25`` from the catalogue when it exists,
else a room-and-corridor building drawn here with NumPy), or ``--world`` (any name or file the
catalogue loads: a real map, whose camera also sorts clutter, walls and doors). The camera's
setup (once per episode) is printed with the world.
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import time

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.ports import Pose
from vlmexplore.sim.robot import SimRobot
from vlmexplore.worlds.world import OUT_OF_BOUNDS, WALL, World


def office_world(size_m: float = 25.0, res: float = 0.05) -> World:
    """A corridor along the middle with rooms on both sides, doors 1 m wide, OOB outside."""
    n = int(round(size_m / res))
    cells = np.full((n, n), OUT_OF_BOUNDS, dtype=np.uint8)
    m = int(1.0 / res)
    cells[m : n - m, m : n - m] = WALL
    inner = slice(m + 2, n - m - 2)
    cells[inner, inner] = 0
    mid = n // 2
    cw = int(1.0 / res)  # corridor half width 1 m
    cells[mid - cw - 2 : mid - cw, inner] = WALL
    cells[mid + cw : mid + cw + 2, inner] = WALL
    room = int(4.0 / res)
    door = int(1.0 / res)
    for x0 in range(m + 2, n - m - 2, room):
        cells[inner, x0 : x0 + 2] = np.where(cells[inner, x0 : x0 + 2] == 0, WALL, cells[inner, x0 : x0 + 2])
        cells[mid - cw + 1 : mid + cw - 1, x0 : x0 + 2] = 0  # keep the corridor open
        d = x0 + room // 2
        cells[mid - cw - 2 : mid - cw, d : d + door] = 0
        cells[mid + cw : mid + cw + 2, d : d + door] = 0
    return World("bench-office", cells, res, (0.0, 0.0, 0.0))


def load(name: str = "generated:office:1:25x25") -> World:
    try:
        from vlmexplore.worlds.catalogue import load_world  # type: ignore[import-not-found]

        return load_world(name)  # type: ignore[no-any-return]
    except Exception:
        return office_world()


def median_ms(fn, repeat: int, blocks: int = 5) -> float:  # type: ignore[no-untyped-def]
    """Median of ``repeat`` timed calls (ms). Run in ``blocks`` blocks; the lowest block median is
    returned, which discounts the moments other processes took the CPU (the load is printed)."""
    meds = []
    for _ in range(blocks):
        times = []
        for _ in range(max(1, repeat // blocks)):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        meds.append(statistics.median(times))
    return 1000.0 * min(meds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--world", default="generated:office:1:25x25")
    args = ap.parse_args()
    world = load(args.world)
    cfg = Config()
    free = np.argwhere(world.cells == 0)
    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    start = None
    from vlmexplore.sim.geometry import Geometry

    geom = Geometry.build(world, cfg.sim.robot_radius_m)
    ok = free[geom.clearance_m[free[:, 0], free[:, 1]] >= 0.5]
    r, c = ok[len(ok) // 2]
    x, y = world.cell_to_world(r, c)
    start = Pose(x, y, 0.0)
    robot = SimRobot(world, cfg, rng, start)
    import os

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (timings grow with load)")
    print(f"world {world.name}: {world.width} x {world.height} cells at {world.resolution} m; "
          f"setup {1000 * (time.perf_counter() - t0):.0f} ms")
    # Sensing steps at many poses (the coverage update moves each time, so it is never skipped).
    poses = ok[rng.choice(len(ok), size=args.repeat, replace=True)]
    pts = [(*world.cell_to_world(int(a), int(b)), float(rng.uniform(-math.pi, math.pi))) for a, b in poses]
    it = itertools.cycle(pts)

    def measure() -> dict[str, float]:
        def step() -> None:
            px, py, pyaw = next(it)
            robot._pose = Pose(px, py, pyaw)
            robot.sense()

        out = {"sense": median_ms(step, args.repeat)}
        # Sensing steps while driving: consecutive poses 0.05 m apart along the corridor, as in a run.
        path = [(x + 0.05 * (i % 60), y, 0.0) for i in range(args.repeat)]
        pit = itertools.cycle(path)

        def drive_step() -> None:
            px, py, pyaw = next(pit)
            robot._pose = Pose(px, py, pyaw)
            robot.sense()

        out["drive"] = median_ms(drive_step, args.repeat)
        out["scan"] = median_ms(lambda: robot.depth.cast(*next(it), rng), args.repeat)
        s = robot.depth.cast(x, y, 0.0, rng)
        out["map"] = median_ms(lambda: robot.mapper.update(s), args.repeat)
        out["cov"] = median_ms(lambda: robot.coverage_tracker.update(*next(it)), args.repeat)
        from vlmexplore.sim.render import Renderer

        t_build = time.perf_counter()
        Renderer(robot.geom, cfg.sim)
        out["render_setup"] = 1000.0 * (time.perf_counter() - t_build)  # once per episode
        robot.render(x, y, 0.0)  # build the robot's renderer once
        out["render"] = median_ms(lambda: robot.render(*next(it)), max(20, args.repeat // 4))

        def spin() -> None:
            for _ in range(9):
                robot.rotate(math.radians(40.0))

        out["spin"] = median_ms(spin, max(10, args.repeat // 10))
        return out

    from vlmexplore.util import jit

    with jit.numpy_only():
        plain = measure()
    fast = measure() if jit.enabled() else None
    rows = [("sense", "sensing step (scan+map+coverage)", "<= 1 ms", "random poses"),
            ("drive", "sensing step while driving", "<= 1 ms", "poses 0.05 m apart"),
            ("scan", "  depth scan (160 beams)", "", ""), ("map", "  mapper update", "", ""),
            ("cov", "  coverage update (5 m, 360 deg)", "", ""), ("render", "render 640x480", "<= 20 ms", ""),
            ("spin", "360 deg spin (9 x 40 deg)", "", ""), ("render_setup", "camera setup (once per episode)", "", "2nd: warm caches")]
    print(f"{'measure':34s} {'NumPy':>10s} {'compiled':>10s} {'ratio':>6s} {'target':>9s}")
    for key, label, target, note in rows:
        f = f"{fast[key]:7.3f} ms" if fast else f"{'off':>10s}"
        ratio = f"{plain[key] / fast[key]:5.2f}x" if fast else ""
        print(f"{label:34s} {plain[key]:7.3f} ms {f} {ratio:>6s} {target:>9s}  {note}")
    if fast is None:
        print("compiled kernels are off (numba missing or VLMEXPLORE_JIT=0)")


if __name__ == "__main__":
    main()
