"""An animated GIF of one episode: the explored area growing along the path, each decision marked.

Built from the episode folder only. The revealed area of each frame is recomputed by casting
rays on the ground-truth cells from poses along ``trajectory.csv`` (the same 5 m / 360° rule as
the privileged coverage, or the episode's own radius and field of view from its config), and
clipped to the final ``revealed`` mask of ``episode.npz`` so that no frame shows more than the
run saw. The last frame is the final mask itself.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from vlmexplore.eval.metrics import Episode, cumulative_distance
from vlmexplore.util.angles import wrap_angle

FREE_SEEN = (212, 212, 212)
FREE_UNSEEN = (97, 97, 97)
WALL_SEEN = (30, 30, 30)
BLANK = (255, 255, 255)
PATH = (31, 119, 180)
DECISION = (255, 127, 14)
ROBOT = (214, 39, 40)
SCAN = (44, 160, 44)
TEXT = (0, 0, 0)
# GIF palette: the frame is drawn with these indices (0 blank, 1 seen, 2 unseen, 3 wall, 4 path,
# 5 decision, 6 robot, 7 scan, 8 text)
PALETTE = [v for rgb in (BLANK, FREE_SEEN, FREE_UNSEEN, WALL_SEEN, PATH, DECISION, ROBOT, SCAN, TEXT) for v in rgb]


def reveal_from(
    blocked: np.ndarray,
    res: float,
    origin: tuple[float, float],
    x: float,
    y: float,
    yaw: float = 0.0,
    radius_m: float = 5.0,
    fov_deg: float = 360.0,
) -> np.ndarray:
    """Cells visible from (x, y): rays every half cell out to ``radius_m`` that stop at the first
    blocked cell (which is itself seen). Returns a bool mask shaped like ``blocked``."""
    h, w = blocked.shape
    out = np.zeros((h, w), dtype=bool)
    n_rays = max(16, int(math.ceil(2 * math.pi * radius_m / (0.7 * res)) * min(fov_deg, 360.0) / 360.0))
    half = math.radians(min(fov_deg, 360.0)) / 2.0
    if fov_deg >= 360.0:
        ang = np.linspace(-math.pi, math.pi, n_rays, endpoint=False)
    else:
        ang = yaw + np.linspace(-half, half, n_rays)
    steps = np.arange(0.0, radius_m, res / 2.0)
    px = x + np.cos(ang)[:, None] * steps[None, :]
    py = y + np.sin(ang)[:, None] * steps[None, :]
    cols = np.floor((px - origin[0]) / res).astype(np.int64)
    rows = np.floor((py - origin[1]) / res).astype(np.int64)
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    rc = np.where(inside, rows, 0)
    cc = np.where(inside, cols, 0)
    hit = blocked[rc, cc] | ~inside
    # visible up to and including the first blocked sample of each ray
    before = np.cumsum(hit, axis=1) - hit  # blocked samples strictly before this one
    vis = (before == 0) & inside
    out[rows[vis], cols[vis]] = True
    return out


class _Revealer:
    """Accumulates the revealed area along the path: the simulator's own privileged-coverage
    tracker when it can be built, else :func:`reveal_from` on sampled poses."""

    def __init__(self, cells: np.ndarray, nav: np.ndarray, res: float, origin: tuple[float, float],
                 radius: float, fov: float) -> None:
        self.blocked = cells != 0
        self.res, self.origin, self.radius, self.fov = res, origin, radius, fov
        self.mask = np.zeros(cells.shape, dtype=bool)
        self.tracker: Any = None
        try:
            from vlmexplore.sim.coverage import CoverageTracker
            from vlmexplore.sim.raycast import PaddedGrid

            pad = int(math.ceil(radius / res)) + 4
            self.tracker = CoverageTracker(PaddedGrid(self.blocked, pad), res, (origin[0], origin[1], 0.0), nav,
                                           radius, fov)
        except Exception:  # noqa: BLE001 - any mismatch: fall back to our own ray casting
            self.tracker = None

    def add(self, x: float, y: float, yaw: float) -> None:
        if self.tracker is not None:
            self.tracker.update(x, y, yaw)
        else:
            self.mask |= reveal_from(self.blocked, self.res, self.origin, x, y, yaw, self.radius, self.fov)

    def revealed(self) -> np.ndarray:
        if self.tracker is not None:
            return np.asarray(self.tracker.revealed_mask(), dtype=bool)
        return self.mask


def _sample_poses(traj: np.ndarray, every_m: float = 0.25, every_rad: float = 0.35) -> np.ndarray:
    """Trajectory rows kept for recomputing the revealed area: one per ``every_m`` metres driven
    or ``every_rad`` radians turned, plus the first and last."""
    if len(traj) == 0:
        return np.zeros(0, dtype=np.int64)
    s = cumulative_distance(traj[:, 1:3])
    keep = [0]
    last_s, last_yaw = s[0], traj[0, 3]
    for i in range(1, len(traj)):
        dyaw = abs(wrap_angle(traj[i, 3] - last_yaw))
        if s[i] - last_s >= every_m or dyaw >= every_rad:
            keep.append(i)
            last_s, last_yaw = s[i], traj[i, 3]
    if keep[-1] != len(traj) - 1:
        keep.append(len(traj) - 1)
    return np.asarray(keep, dtype=np.int64)


def animate_episode(ep: Episode, path: Path, frames: int = 60, max_px: int = 520, fps: float = 10.0) -> Path | None:
    """Write a GIF of ``ep`` to ``path``; None when the folder lacks the arrays or a path."""
    arr = ep.arrays()
    traj = ep.trajectory
    if "world_cells" not in arr or len(traj) < 2:
        return None
    cells = np.asarray(arr["world_cells"])
    nav = np.asarray(arr["navigable"], dtype=bool) if "navigable" in arr else cells == 0
    final = np.asarray(arr["revealed"], dtype=bool) if "revealed" in arr else np.ones_like(nav)
    res = float(np.asarray(arr.get("resolution", 0.05)))
    origin_arr = np.asarray(arr.get("origin", np.zeros(3)), dtype=float).ravel()
    origin = (float(origin_arr[0]), float(origin_arr[1]))
    sim_cfg = (ep.result.get("config") or {}).get("sim") or {}
    radius = float(sim_cfg.get("coverage_radius_m", 5.0) or 5.0)
    fov = float(sim_cfg.get("coverage_fov_deg", 360.0) or 360.0)

    # crop to the building
    inside = np.argwhere(cells != 2)
    if len(inside) == 0:
        inside = np.argwhere(np.ones_like(nav))
    pad = max(2, int(round(0.5 / res)))
    r0, c0 = np.maximum(inside.min(axis=0) - pad, 0)
    r1, c1 = np.minimum(inside.max(axis=0) + pad + 1, cells.shape)
    side = max(r1 - r0, c1 - c0)
    f = max_px / side  # pixels per cell (up or down)
    band = 30  # two lines of text above the map
    out_w, out_h = max(1, int(round((c1 - c0) * f))), max(1, int(round((r1 - r0) * f)))

    def to_px(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        col = (x - origin[0]) / res - c0
        row = (y - origin[1]) / res - r0
        return col * f, (r1 - r0 - row) * f + band  # +y up, below the text band

    s = cumulative_distance(traj[:, 1:3])
    total = float(s[-1])
    revealer = _Revealer(cells, nav, res, origin, radius, fov)
    # every row for the simulator's tracker (it skips repeated cells), sampled rows otherwise
    poses = np.arange(len(traj)) if revealer.tracker is not None else _sample_poses(traj)
    n_frames = max(2, min(frames, int(total / 0.2) + 2))
    out_frames: list[Image.Image] = []
    p = 0
    dec = [(float(d.get("t", math.nan)), d.get("pose") or [math.nan, math.nan]) for d in ep.decisions]
    scans = np.asarray(ep.result.get("scan_points") or [], dtype=float).reshape(-1, 2)
    for k in range(n_frames):
        upto = total * k / (n_frames - 1)
        last = k == n_frames - 1
        while p < len(poses) and s[poses[p]] <= upto + 1e-9:
            i = int(poses[p])
            revealer.add(float(traj[i, 1]), float(traj[i, 2]), float(traj[i, 3]))
            p += 1
        shown = final if last else (revealer.revealed() & final)
        img = np.zeros(cells.shape, dtype=np.uint8)  # palette indices (see PALETTE)
        img[nav & shown] = 1
        img[nav & ~shown] = 2
        img[(cells == 1) & shown] = 3
        crop = img[r0:r1, c0:c1][::-1]
        frame = Image.fromarray(np.ascontiguousarray(crop), mode="P").resize((out_w, out_h), Image.Resampling.NEAREST)
        canvas = Image.new("P", (out_w, out_h + band), 0)
        canvas.paste(frame, (0, band))
        frame = canvas
        frame.putpalette(PALETTE)
        draw = ImageDraw.Draw(frame)
        j = int(np.searchsorted(s, upto, side="right"))
        j = max(1, min(j, len(traj)))
        px, py = to_px(traj[:j, 1], traj[:j, 2])
        if j >= 2:
            draw.line(list(zip(px.tolist(), py.tolist(), strict=True)), fill=4, width=2)
        t_now = float(traj[j - 1, 0])
        for x, y in scans:
            near = np.hypot(traj[:j, 1] - x, traj[:j, 2] - y).min() < 0.3
            if near:
                sx, sy = to_px(np.array([x]), np.array([y]))
                draw.ellipse([sx[0] - 2, sy[0] - 2, sx[0] + 2, sy[0] + 2], fill=7)
        n_dec = 0
        for t, pose in dec:
            if (math.isfinite(t) and t <= t_now + 1e-6 and len(pose) >= 2
                    and all(isinstance(v, (int, float)) and math.isfinite(v) for v in pose[:2])):
                n_dec += 1
                dx, dy = to_px(np.array([float(pose[0])]), np.array([float(pose[1])]))
                draw.ellipse([dx[0] - 4, dy[0] - 4, dx[0] + 4, dy[0] + 4], outline=5, width=2)
                draw.text((dx[0] + 5, dy[0] - 12), str(n_dec), fill=5)
        rx, ry = px[-1], py[-1]
        draw.ellipse([rx - 4, ry - 4, rx + 4, ry + 4], fill=6)
        yaw = float(traj[j - 1, 3])
        draw.line([rx, ry, rx + 10 * math.cos(yaw), ry - 10 * math.sin(yaw)], fill=6, width=2)
        cov = 100.0 * float((shown & nav).sum()) / max(1, int(nav.sum()))
        if len(ep.coverage):
            cov = 100.0 * float(np.interp(upto, ep.coverage[:, 0], ep.coverage[:, 1]))
        draw.text((3, 2), f"{ep.world}  {ep.method}  seed {ep.seed}", fill=8)
        draw.text((3, 16), f"{upto:6.1f} m   {cov:5.1f}% explored   {n_dec} decisions", fill=8)
        out_frames.append(frame)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    durations = [int(1000 / fps)] * (len(out_frames) - 1) + [2000]
    out_frames[0].save(tmp, format="GIF", save_all=True, append_images=out_frames[1:], duration=durations, loop=0)
    tmp.replace(path)
    return path
