"""A forward depth camera turned into a laser scan, the way ``depthimage_to_laserscan`` does it.

The camera is a pinhole with ``camera_hfov_deg`` horizontal field of view and ``scan_beams``
image columns. ``depthimage_to_laserscan`` takes the middle rows of the depth image and turns each
column ``u`` into one beam at angle ``-atan((u - cx) / fx)`` (so the beams are *not* uniformly
spaced) with range ``hypot(x, z)``. In a 2D world with vertical walls every row of the strip sees
the same wall, so one ray per column gives the same scan. The camera clips *depth* (z, along the
optical axis) at ``depth_range_m``, as Habitat's depth sensor does, so a side beam reaches
``depth_range_m / cos(angle)``. A beam with no wall within range gives no return (``inf``): it
still clears the cells it crossed, but marks no hit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vlmexplore.core.config import SimConfig
from vlmexplore.sim import kernels
from vlmexplore.sim.geometry import Geometry
from vlmexplore.sim.raycast import PaddedGrid, RayTable, face_distance, first_blocked, uniform_table

N_DIRECTIONS = 4096  # angular resolution of the ray table (0.088 degrees)


def pinhole_beam_angles(n_beams: int, hfov_rad: float) -> np.ndarray:
    """Beam angles (radians, robot frame, CCW positive) of the image columns, increasing order.

    Column ``u`` (0 = left) has its centre at ``u + 0.5``; ``cx = n / 2``; ``fx = cx / tan(hfov/2)``.
    """
    cx = n_beams / 2.0
    fx = cx / math.tan(hfov_rad / 2.0)
    u = np.arange(n_beams, dtype=np.float64) + 0.5
    ang = -np.arctan((u - cx) / fx)  # left columns look left (positive yaw)
    return ang[::-1].copy()  # right to left, like a LaserScan from angle_min to angle_max


@dataclass
class Scan:
    """One laser scan and the cell walks behind it (what the mapper needs)."""

    angles: np.ndarray  # float64 (n,) beam angles in the world frame
    ranges: np.ndarray  # float64 (n,) metres; inf = no return
    origin: tuple[float, float]  # sensor position (x, y)
    end_xy: np.ndarray  # float64 (n, 2) beam end points (returns: hit point; no return: at reach)
    hit_idx: np.ndarray  # padded flat indices of the cells marked occupied (returns only)
    miss_idx: np.ndarray  # padded flat indices of the cells the beams crossed (free)


class DepthScanner:
    """Casts the scan on the ground truth through precomputed integer cell walks."""

    def __init__(self, geom: Geometry, cfg: SimConfig, padded: PaddedGrid | None = None) -> None:
        self.geom = geom
        self.res = float(geom.world.resolution)
        self.ox, self.oy = float(geom.world.origin[0]), float(geom.world.origin[1])
        self.range_max = float(cfg.depth_range_m)
        self.range_min = float(cfg.depth_min_range_m)
        self.noise_std = float(cfg.range_noise_std_m)
        hfov = math.radians(cfg.camera_hfov_deg)
        if not (0 < hfov < math.pi):
            raise ValueError("camera_hfov_deg must lie in (0, 180)")
        self.rel_angles = pinhole_beam_angles(int(cfg.scan_beams), hfov)
        # Depth (z) is clipped at range_max: a beam at angle a reaches range_max / cos(a).
        self.reach_m = self.range_max / np.cos(self.rel_angles)
        self.reach_cells = (self.reach_m / self.res).astype(np.float32)
        # The mapper's range (RTAB-Map's Grid/RangeMax): returns beyond it mark no obstacle and
        # free space is cleared only up to it. 0 = the camera's full range.
        mr = float(cfg.map_range_m)
        self.map_range_m = mr if mr > 0 else math.inf
        self.map_reach_cells = np.minimum(self.reach_cells, np.float32(self.map_range_m / self.res))
        reach = int(math.ceil(float(self.reach_cells.max()))) + 2
        self.table: RayTable = uniform_table(N_DIRECTIONS, reach)
        pad = self.table.length + 2
        self.padded = padded if padded is not None and padded.pad >= pad else PaddedGrid(geom.blocked, pad)
        self.flat_off = self.padded.flat_offsets(self.table.dr, self.table.dc)
        self.cos_t = np.cos(self.table.angles)
        self.sin_t = np.sin(self.table.angles)
        self._cols = np.arange(self.table.length, dtype=np.int32)
        self.dist_cells = geom.distance_m / np.float32(self.res)
        self._neg_x = self.cos_t < 0
        self._neg_y = self.sin_t < 0
        # walk entries that can lie within the mapper's reach: entry j is entered at a distance
        # of at least j / sqrt(2) (a 4-connected walk), so none past sqrt(2) x the reach
        self._map_k = min(self.table.length, int(math.ceil(float(self.map_reach_cells.max()) * math.sqrt(2.0))) + 3)

    def cast(self, x: float, y: float, yaw: float, rng: np.random.Generator | None = None) -> Scan:
        res = self.res
        px = (x - self.ox) / res  # position in cell units
        py = (y - self.oy) / res
        r0 = int(math.floor(py))
        c0 = int(math.floor(px))
        base = self.padded.flat(r0, c0)
        angles = yaw + self.rel_angles
        dirs = self.table.direction_index(angles)
        # Walk entry j lies at most j cells from the start: entries nearer than the distance field's
        # value (to the nearest blocked cell) are open and need no test.
        h, w = self.dist_cells.shape
        j0 = int(self.dist_cells[r0, c0]) - 1 if 0 <= r0 < h and 0 <= c0 < w else 0
        noisy = self.noise_std > 0 and rng is not None
        fused = None if noisy else kernels.cast_beams.compiled()
        if fused is not None:
            ca, sa = np.cos(angles), np.sin(angles)
            pd = self.padded
            ranges, end_xy, hit_idx, miss_idx = fused(
                pd.blocked, pd.hp, pd.wp, pd.pad, self.flat_off, self.table.t_enter, self.table.side, self._neg_x,
                self._neg_y, dirs, int(base), max(0, min(j0, self.table.length - 1)), px, py, px - (c0 + 0.5),
                py - (r0 + 0.5), ca, sa, float(x), float(y), res, self.reach_m, self.range_min,
                self.map_range_m + 1e-9, self.map_reach_cells, self._map_k)
            return Scan(angles, ranges, (x, y), end_xy, hit_idx, miss_idx)
        first = first_blocked(self.padded.blocked, self.flat_off, dirs, base, start=j0)
        first = np.where(first < 0, self.table.length - 1, first)  # cannot happen: the padding is blocked
        rows = np.arange(dirs.size)
        te_first = self.table.t_enter[dirs, first].astype(np.float64)
        side = self.table.side[dirs, first]
        hit_flat = self.flat_off[dirs, first] + np.int32(base)
        hr, hc = self.padded.unflat(hit_flat)
        ca = np.cos(angles)
        sa = np.sin(angles)
        # Exact distance from the true position to the crossed face line of the hit cell; the
        # fallback (corners) is the table distance from the cell centre, projected.
        t_table = te_first - ((px - (c0 + 0.5)) * ca + (py - (r0 + 0.5)) * sa)
        t_cells = face_distance(self.padded, px, py, ca, sa, hr, hc, side, self.cos_t[dirs] < 0, self.sin_t[dirs] < 0, t_table)
        ranges = t_cells * res
        has_return = ranges <= self.reach_m + 1e-9
        if noisy:
            assert rng is not None
            ranges = ranges + rng.normal(0.0, self.noise_std, size=ranges.shape)
            ranges = np.minimum(ranges, self.reach_m)
        has_return &= ranges >= self.range_min
        ranges = np.where(has_return, ranges, np.inf)
        # The cells each beam crossed (misses) and its end cell (hit), within the mapper's range:
        # walks are read only as far as the farthest end (the mapper's range, not the camera's).
        map_ret = has_return & (ranges <= self.map_range_m + 1e-9)
        k = self._map_k
        if noisy:
            r_centre = ranges / res + ((px - (c0 + 0.5)) * ca + (py - (r0 + 0.5)) * sa)
            lim = np.where(map_ret, r_centre, self.map_reach_cells)[:, None]
            kk = max(k, int(first[map_ret].max()) + 1) if map_ret.any() else k
            end = np.count_nonzero(self.table.t_enter[dirs, :kk] < lim, axis=1) - 1
            end = np.clip(np.minimum(end, first), 0, None)
            end = np.where(map_ret, end, end + 1)
            end = np.minimum(end, first)
        else:
            end = first.copy()
            nr = np.flatnonzero(~map_ret)
            if nr.size:  # beams without a return (in map range) clear the cells they enter within reach
                kern = kernels.entries_within.compiled()
                if kern is not None:
                    end[nr] = kern(self.table.t_enter, dirs, nr, self.map_reach_cells[nr], k, first)
                else:
                    reach = self.map_reach_cells[nr, None]
                    end_nr = np.count_nonzero(self.table.t_enter[dirs[nr], :k] < reach, axis=1)
                    end[nr] = np.minimum(end_nr, first[nr])
        k = kernels.scan_cells.compiled()
        if k is not None:
            miss_idx, hit_idx = k(self.flat_off, dirs, end.astype(np.int64, copy=False), int(base), map_ret)
        else:
            m = int(end.max()) + 1
            idx = self.flat_off[dirs, :m] + np.int32(base)  # (n, m): only as far as the farthest end
            miss_mask = self._cols[None, :m] < end[:, None]
            miss_idx = np.compress(miss_mask.ravel(), idx.ravel())
            hit_idx = idx[rows, end][map_ret]
        d = np.where(has_return, ranges, self.reach_m)
        end_xy = np.stack([x + d * ca, y + d * sa], axis=1)
        return Scan(angles, ranges, (x, y), end_xy, hit_idx, miss_idx)
