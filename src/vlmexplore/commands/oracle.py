"""``vlmexplore oracle``: the length of a short coverage tour planned on the known map (a reference).

    vlmexplore oracle --world W [--start X,Y,YAW | --random-start --seed N] [--target 0.99]
                      [--spacing 0.75] [--json] [--png FILE]

The start is the one ``vlmexplore explore`` uses with the same ``--world``, ``--start``,
``--random-start`` and ``--seed``, so the two distances compare.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from vlmexplore.core.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "oracle",
        help="plan a short coverage tour knowing the whole map (a reference distance, not a bound)",
        description="Greedy set cover of viewpoints under the 5 m / 360-degree rule, ordered by TSP, "
        "joined by shortest paths. Prints the distance to reach the coverage target.",
    )
    p.add_argument("--world", default="office", help="catalogue name or map file (as for explore)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start pose with --random-start, as for explore")
    p.add_argument("--random-start", action="store_true",
                   help="start at a random safe pose chosen by --seed instead of the world's start, as for explore")
    p.add_argument("--start", default=None, metavar="X,Y[,YAW]",
                   help="start pose (default: the world's start, as 'vlmexplore worlds show' prints it)")
    p.add_argument("--target", type=float, default=0.99, help="coverage to reach, 0..1 (default 0.99)")
    p.add_argument("--spacing", type=float, default=0.75, help="candidate viewpoint lattice, metres (default 0.75)")
    p.add_argument("--radius", type=float, default=5.0, help="view radius, metres (default 5.0, the paper's)")
    p.add_argument("--robot-radius", type=float, default=0.18, help="robot radius, metres (default 0.18)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--png", default=None, metavar="FILE", help="draw the tour into FILE")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vlmexplore.core.config import SimConfig
    from vlmexplore.eval.oracle import draw_oracle, plan_oracle
    from vlmexplore.worlds.catalogue import load_world
    from vlmexplore.worlds.label import world_label
    from vlmexplore.worlds.resample import resample
    from vlmexplore.worlds.start import parse_start, resolve_start

    for name, v in (("--target", args.target), ("--spacing", args.spacing), ("--radius", args.radius),
                    ("--robot-radius", args.robot_radius)):
        if not math.isfinite(v) or v <= 0:
            raise UserError(f"{name} must be a positive number, got {v}")
    if args.target > 1:
        raise UserError(f"--target is a fraction in (0, 1], got {args.target}")
    start_seed = args.seed if args.random_start else None  # as explore: the world's start unless asked
    world = resample(load_world(args.world, seed=start_seed), SimConfig().grid_cell_m)  # the simulator's grid
    start = resolve_start(world, parse_start(args.start) if args.start is not None else None, args.robot_radius)
    try:
        result = plan_oracle(world, start, robot_radius_m=args.robot_radius, radius_m=args.radius,
                             target=args.target, spacing_m=args.spacing, label=world_label(args.world))
    except ValueError as exc:  # the simulator's geometry refuses the start
        raise UserError(str(exc)) from None
    if args.png:
        from vlmexplore.worlds.render import save_png

        try:
            save_png(args.png, draw_oracle(world, result))
        except OSError as exc:
            raise UserError(f"cannot write {args.png}: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps(result.to_dict()))
    else:
        print(f"oracle {result.world}: {result.distance_m:.1f} m to {100 * result.target:.0f}% coverage "
              f"({result.n_viewpoints} viewpoints, full tour {result.full_tour_m:.1f} m, coverage "
              f"{100 * result.coverage:.1f}%; MST of viewpoints {result.mst_m:.1f} m, lower bound ~"
              f"{result.lower_bound_m:.1f} m)", file=sys.stdout)
    return 0
