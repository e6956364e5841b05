"""The decision-set format (version 2): data only, checked field by field.

A decision set is a folder::

    manifest.jsonl     line 1: the header; then one line per decision, in episode order
    README.md          this format, in words, and how the set was made
    e/<episode>.xz     per episode: the robot's maps, paths and frontier contours (xz, raw arrays)
    d/<id>/f<i>.png    only in sets of worlds outside the catalogue: the image facing frontier i

The header: ``format``, ``version`` (an integer), ``vlmexplore`` (the version that made it),
``preset``, ``loop_config_hash`` (:func:`vlmexplore.core.config.loop_config_hash`), ``config``
(the full config of its episodes, for reading only), ``images`` (``render``: frontier images are
rendered on load by the deterministic simulator from the world, the pose and the bearing;
``stored``: they are files of the set), ``episodes`` ([{episode, world, seed, random_start, start,
blob, blob_bytes, ...}]) and ``decisions`` (their number).

A decision line: ``id`` (unique), ``episode``, ``order`` (0.. within the episode), ``step``,
``kind`` (``decision_point`` or ``sweep_decision``), ``pose``, ``candidates`` ([{goal, centroid,
size, distance_m, path_m, points}]; ``path_m`` is null where the robot's map had no path),
``frontiers`` (every contour the detector kept, drawn unnumbered: [{goal, centroid, size,
points}]), ``decision_points``, ``blacklist``, ``scan_points``, ``grid`` ({offset, shape, origin,
resolution}), ``trajectory`` ({offset, n}), ``contours`` ({offset, n}): where its arrays lie in the
episode's blob; ``cost_m`` (each candidate's continuation distance), ``regret_m`` (cost minus the
least cost), ``best``, ``level``, ``chosen`` (the recorded robot's choice), ``outcome``, and, in a
``stored`` set, ``files`` ({"frontiers": [...]}).

Nothing in a set chooses where requests go, which local files are read or where files are
written: the config it holds is never applied (only its ``preset`` name, checked against the known
presets, selects the drawing rules), and every name in it is read through
:class:`~vlmexplore.util.untrusted.UntrustedFolder`.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.errors import UserError
from vlmexplore.util.untrusted import UntrustedFolder, finite

FORMAT = "vlmexplore-decisions"
VERSION = 2
MANIFEST = "manifest.jsonl"
MAX_MANIFEST_BYTES = 64 * 1024 * 1024
MAX_BLOB_BYTES = 64 * 1024 * 1024  # compressed, per episode
MAX_BLOB_RAW_BYTES = 1 << 30  # decompressed, per episode
MAX_IMAGE_BYTES = 16 * 1024 * 1024
MAX_GRID_CELLS = 4000 * 4000
MAX_DECISIONS = 100_000
MAX_CANDIDATES = 64
MAX_LIST = 100_000
BEST_WITHIN_M = 0.5  # a choice within this of the best counts as a best choice; decisions whose
# candidates all cost within this of each other are kept out of the score
KINDS = ("decision_point", "sweep_decision")
PRESETS = ("default", "paper")
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]{0,127}$")
OWN_FILES = (MANIFEST, "README.md", "prompt.txt", "e", "d", ".episodes")  # what `make` writes (and --force removes)


class DecisionSetError(UserError):
    pass


@dataclass
class Decision:
    """One checked decision line (``raw`` keeps the line as read)."""

    id: str
    episode: str
    order: int
    step: int
    kind: str
    pose: tuple[float, float, float]
    candidates: list[dict[str, Any]]
    cost_m: list[float]
    chosen: int
    raw: dict[str, Any] = field(repr=False)

    @property
    def regret_m(self) -> list[float]:
        best = min(self.cost_m)
        return [c - best for c in self.cost_m]


@dataclass
class Episode:
    name: str
    world: str
    seed: int
    random_start: bool
    blob: str
    blob_bytes: int
    raw: dict[str, Any] = field(repr=False)


@dataclass
class DecisionSet:
    root: Path
    header: dict[str, Any]
    decisions: list[Decision]
    episodes_by_name: dict[str, Episode]
    folder: UntrustedFolder
    content_hash: str
    _blobs: dict[str, bytes] = field(default_factory=dict, repr=False)

    @property
    def images(self) -> str:
        return str(self.header["images"])

    @property
    def preset(self) -> str:
        return str(self.header["preset"])

    def episodes(self) -> list[list[Decision]]:
        """Decisions grouped by episode (in the manifest's order), each group in order."""
        groups: dict[str, list[Decision]] = {}
        for d in self.decisions:
            groups.setdefault(d.episode, []).append(d)
        return [sorted(g, key=lambda d: d.order) for g in groups.values()]

    def blob(self, episode: str) -> bytes:
        if episode not in self._blobs:
            self._blobs.clear()  # one episode at a time: bounded memory
            ep = self.episodes_by_name[episode]
            self._blobs[episode] = self.folder.read_lzma(ep.blob, MAX_BLOB_BYTES, ep.blob_bytes, "blob")
        return self._blobs[episode]

    def arrays(self, d: Decision) -> dict[str, np.ndarray]:
        """The robot's occupancy map, its path and the frontier contours at decision ``d``."""
        blob = self.blob(d.episode)
        g, t, c = d.raw["grid"], d.raw["trajectory"], d.raw["contours"]
        h, w = g["shape"]
        grid = np.frombuffer(blob, np.int8, h * w, g["offset"]).reshape(h, w)
        traj = np.frombuffer(blob, "<f4", 2 * t["n"], t["offset"]).reshape(-1, 2).astype(float)
        pts = np.frombuffer(blob, "<f4", 2 * c["n"], c["offset"]).reshape(-1, 2).astype(float)
        return {"grid": grid, "trajectory": traj, "contours": pts}

    def stored_image(self, d: Decision, i: int) -> np.ndarray:
        return self.folder.read_image(d.raw["files"]["frontiers"][i], MAX_IMAGE_BYTES, f"decision {d.id} files")


def builtin_set() -> Path:
    """The standard set shipped in the package."""
    return Path(str(resources.files("vlmexplore").joinpath("data/decisions/standard")))


# ---- checking ---------------------------------------------------------------------------------

class _Check:
    def __init__(self, folder: UntrustedFolder, line: int) -> None:
        self.folder, self.line = folder, line

    def fail(self, fld: str, what: str) -> Exception:
        return self.folder.fail(f"{MANIFEST} line {self.line}, field {fld}: {what}")

    def get(self, obj: dict[str, Any], key: str, fld: str | None = None) -> Any:
        if key not in obj:
            raise self.fail(fld or key, "missing")
        return obj[key]

    def int_(self, v: Any, fld: str, lo: int = 0, hi: int = 2**31) -> int:
        if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
            raise self.fail(fld, f"must be an integer in [{lo}, {hi}], got {_shown(v)}")
        return v

    def num(self, v: Any, fld: str, lo: float = -1e9, hi: float = 1e9) -> float:
        if not finite(v) or not lo <= float(v) <= hi:
            raise self.fail(fld, f"must be a finite number in [{lo:g}, {hi:g}], got {_shown(v)}")
        return float(v)

    def str_(self, v: Any, fld: str, max_len: int = 200) -> str:
        if not isinstance(v, str) or len(v) > max_len:
            raise self.fail(fld, f"must be a string of at most {max_len} characters, got {_shown(v)}")
        return v

    def name(self, v: Any, fld: str) -> str:
        s = self.str_(v, fld, 128)
        if not NAME_RE.match(s):
            raise self.fail(fld, f"{_shown(s)} is not a plain name (letters, digits, . _ + -)")
        return s

    def list_(self, v: Any, fld: str, max_len: int = MAX_LIST, min_len: int = 0) -> list[Any]:
        if not isinstance(v, list) or not min_len <= len(v) <= max_len:
            raise self.fail(fld, f"must be a list of {min_len} to {max_len} items, got {_shown(v)}")
        return v

    def obj(self, v: Any, fld: str) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise self.fail(fld, f"must be an object, got {_shown(v)}")
        return v

    def point(self, v: Any, fld: str, n: int = 2) -> tuple[float, ...]:
        items = self.list_(v, fld, n, n)
        return tuple(self.num(x, f"{fld}[{i}]") for i, x in enumerate(items))

    def points(self, v: Any, fld: str) -> list[tuple[float, ...]]:
        return [self.point(p, f"{fld}[{i}]") for i, p in enumerate(self.list_(v, fld))]


def _shown(v: Any) -> str:
    text = repr(v) if not isinstance(v, dict | list) else type(v).__name__
    return text if len(text) <= 40 else text[:37] + "..."


def _check_header(folder: UntrustedFolder, h: Any) -> dict[str, Any]:
    c = _Check(folder, 1)
    if not isinstance(h, dict) or h.get("format") != FORMAT:
        raise folder.fail(f"{MANIFEST} does not start with a {FORMAT} header")
    version = h.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise c.fail("version", f"must be an integer, got {_shown(version)}")
    if version != VERSION:
        raise folder.fail(f"format version {version}; this vlmexplore reads version {VERSION}: remake the set "
                          "with `vlmexplore decisions make`")
    if c.get(h, "preset") not in PRESETS:
        raise c.fail("preset", f"must be one of {', '.join(PRESETS)}, got {_shown(h['preset'])}")
    if c.get(h, "images") not in ("render", "stored"):
        raise c.fail("images", f"must be render or stored, got {_shown(h['images'])}")
    c.str_(c.get(h, "loop_config_hash"), "loop_config_hash", 100)
    if "config" in h:
        c.obj(h["config"], "config")
    eps = c.list_(c.get(h, "episodes"), "episodes", 10_000, 1)
    names: set[str] = set()
    for i, e in enumerate(eps):
        f = f"episodes[{i}]"
        c.obj(e, f)
        name = c.name(c.get(e, "episode", f + ".episode"), f + ".episode")
        if name in names:
            raise c.fail(f + ".episode", f"{name!r} appears twice")
        names.add(name)
        world = c.str_(c.get(e, "world", f + ".world"), f + ".world", 300)
        if h["images"] == "render":
            _check_world_id(c, world, f + ".world")
        c.int_(c.get(e, "seed", f + ".seed"), f + ".seed", 0, 2**31)
        if not isinstance(e.get("random_start", False), bool):
            raise c.fail(f + ".random_start", "must be true or false")
        c.str_(c.get(e, "blob", f + ".blob"), f + ".blob", 300)
        c.int_(c.get(e, "blob_bytes", f + ".blob_bytes"), f + ".blob_bytes", 0, MAX_BLOB_RAW_BYTES)
    return h


GENERATED_RE = re.compile(r"generated:[a-z]+(:\d{1,9}(:\d{1,3}x\d{1,3})?)?")


def renders_images(world: str) -> bool:
    """Whether a set can name ``world`` and render its images on load: a catalogue name or a
    ``generated:STYLE[:SEED[:WxH]]`` spec (worlds the package builds itself), never a file."""
    from vlmexplore.worlds.catalogue import CATALOGUE

    return bool(GENERATED_RE.fullmatch(world)) or world in {e.name for e in CATALOGUE}


def _check_world_id(c: _Check, world: str, fld: str) -> None:
    if not renders_images(world):
        raise c.fail(fld, f"{_shown(world)} is neither a catalogue world nor a generated:STYLE:SEED:WxH spec")


def _check_decision(c: _Check, d: Any, header: dict[str, Any], eps: dict[str, Episode]) -> Decision:
    c.obj(d, "decision")
    did = c.name(c.get(d, "id"), "id")
    episode = c.str_(c.get(d, "episode"), "episode", 128)
    if episode not in eps:
        raise c.fail("episode", f"{_shown(episode)} is not an episode of the header")
    order = c.int_(c.get(d, "order"), "order", 0, MAX_DECISIONS)
    step = c.int_(c.get(d, "step"), "step", 0, 10**7)
    kind = c.get(d, "kind")
    if kind not in KINDS:
        raise c.fail("kind", f"must be one of {', '.join(KINDS)}, got {_shown(kind)}")
    pose = c.point(c.get(d, "pose"), "pose", 3)
    cands = c.list_(c.get(d, "candidates"), "candidates", MAX_CANDIDATES, 2)
    n = len(cands)
    n_points = 0
    for i, cand in enumerate(cands):
        f = f"candidates[{i}]"
        c.obj(cand, f)
        c.point(c.get(cand, "goal", f + ".goal"), f + ".goal")
        c.point(c.get(cand, "centroid", f + ".centroid"), f + ".centroid")
        c.int_(c.get(cand, "size", f + ".size"), f + ".size", 0, 10**7)
        c.num(c.get(cand, "distance_m", f + ".distance_m"), f + ".distance_m", 0)
        pm = c.get(cand, "path_m", f + ".path_m")
        if pm is not None:
            c.num(pm, f + ".path_m", 0)
        n_points += c.int_(c.get(cand, "points", f + ".points"), f + ".points", 0, 10**7)
    for i, fr in enumerate(c.list_(d.get("frontiers", []), "frontiers", 1000)):
        f = f"frontiers[{i}]"
        c.obj(fr, f)
        c.point(c.get(fr, "goal", f + ".goal"), f + ".goal")
        c.point(c.get(fr, "centroid", f + ".centroid"), f + ".centroid")
        c.int_(c.get(fr, "size", f + ".size"), f + ".size", 0, 10**7)
        n_points += c.int_(c.get(fr, "points", f + ".points"), f + ".points", 0, 10**7)
    for key in ("decision_points", "blacklist", "scan_points"):
        c.points(d.get(key, []), key)
    costs = [c.num(x, f"cost_m[{i}]", 0, 1e7) for i, x in enumerate(c.list_(c.get(d, "cost_m"), "cost_m", n, n))]
    regrets = c.list_(c.get(d, "regret_m"), "regret_m", n, n)
    least = min(costs)
    for i, r in enumerate(regrets):
        if abs(c.num(r, f"regret_m[{i}]", 0, 1e7) - (costs[i] - least)) > 0.01:
            raise c.fail(f"regret_m[{i}]", "is not cost_m minus the least cost")
    chosen = c.int_(c.get(d, "chosen"), "chosen", 0, n - 1)
    c.int_(c.get(d, "best"), "best", 0, n - 1)
    if "level" in d:
        c.num(d["level"], "level", 0, 1)
    if "outcome" in d:
        c.str_(d["outcome"], "outcome", 100)
    # where the arrays lie in the episode's blob
    size = eps[episode].blob_bytes
    g = c.obj(c.get(d, "grid"), "grid")
    h, w = (c.int_(x, f"grid.shape[{i}]", 1, 100_000) for i, x in enumerate(c.list_(c.get(g, "shape", "grid.shape"), "grid.shape", 2, 2)))
    if h * w > MAX_GRID_CELLS:
        raise c.fail("grid.shape", f"{h}x{w} cells; the limit is {MAX_GRID_CELLS}")
    c.point(c.get(g, "origin", "grid.origin"), "grid.origin", 3)
    c.num(c.get(g, "resolution", "grid.resolution"), "grid.resolution", 1e-3, 10)
    _span(c, g, "grid", h * w, size)
    t = c.obj(c.get(d, "trajectory"), "trajectory")
    _span(c, t, "trajectory", 8 * c.int_(c.get(t, "n", "trajectory.n"), "trajectory.n", 0, 10**7), size)
    k = c.obj(c.get(d, "contours"), "contours")
    if c.int_(c.get(k, "n", "contours.n"), "contours.n", 0, 10**8) != n_points:
        raise c.fail("contours.n", "is not the sum of the candidates' and frontiers' points")
    _span(c, k, "contours", 8 * n_points, size)
    if header["images"] == "stored":
        files = c.obj(c.get(d, "files"), "files")
        for i, rel in enumerate(c.list_(c.get(files, "frontiers", "files.frontiers"), "files.frontiers", n, n)):
            c.folder.path(rel, f"{MANIFEST} line {c.line}, field files.frontiers[{i}]")
    return Decision(did, episode, order, step, str(kind), pose, cands, costs, chosen, d)  # type: ignore[arg-type]


def _span(c: _Check, obj: dict[str, Any], fld: str, nbytes: int, size: int) -> None:
    off = c.int_(c.get(obj, "offset", fld + ".offset"), fld + ".offset", 0, MAX_BLOB_RAW_BYTES)
    if off + nbytes > size:
        raise c.fail(fld + ".offset", "points past the end of the episode's blob")


def read_set(path: str | Path) -> DecisionSet:
    """Read and check a decision set; every problem is one line naming the file, line and field."""
    root = Path(path)
    folder = UntrustedFolder(root, f"decision set {root}", DecisionSetError)
    rows = folder.read_jsonl(MANIFEST, MAX_MANIFEST_BYTES) if folder.path(MANIFEST).exists() else None
    if not rows:
        raise folder.fail(f"no {MANIFEST} (make a set with `vlmexplore decisions make`)")
    if rows[0][0] != 1:
        raise folder.fail(f"{MANIFEST} starts with an empty line")
    header = _check_header(folder, rows[0][1])
    eps: dict[str, Episode] = {}
    for e in header["episodes"]:
        folder.path(e["blob"], f"{MANIFEST} line 1, field episodes.blob")
        eps[e["episode"]] = Episode(e["episode"], e["world"], e["seed"], bool(e.get("random_start", False)),
                                    e["blob"], e["blob_bytes"], e)
    if len(rows) - 1 > MAX_DECISIONS:
        raise folder.fail(f"{MANIFEST} holds more than {MAX_DECISIONS} decisions")
    decisions: list[Decision] = []
    ids: set[str] = set()
    orders: set[tuple[str, int]] = set()
    for line, value in rows[1:]:
        c = _Check(folder, line)
        d = _check_decision(c, value, header, eps)
        if d.id in ids:
            raise c.fail("id", f"{d.id!r} appears twice")
        if (d.episode, d.order) in orders:
            raise c.fail("order", f"{d.order} appears twice in episode {d.episode!r}")
        ids.add(d.id)
        orders.add((d.episode, d.order))
        decisions.append(d)
    if not decisions:
        raise folder.fail(f"{MANIFEST} holds no decisions")
    # The content hash (what a score folder is keyed on) covers the manifest and every blob; each
    # blob is read once, and checked to decompress to exactly its stated length (about 0.5 s for 100 MB).
    h = hashlib.sha256(folder.read_bytes(MANIFEST, MAX_MANIFEST_BYTES))
    for name in sorted(eps):
        data = folder.read_bytes(eps[name].blob, MAX_BLOB_BYTES, "blob")
        folder.unxz(eps[name].blob, data, eps[name].blob_bytes)
        h.update(data)
    return DecisionSet(root, header, decisions, eps, folder, h.hexdigest()[:16])


def scored_candidates(d: Decision) -> tuple[list[int], str]:
    """The candidates of ``d`` that are put to a contender (those with a path on the robot's map)
    and, when the decision is kept out of the score, why (else "")."""
    if max(d.cost_m) <= 1e-9:
        return [], "after_target"  # the coverage target was already reached: every choice costs 0
    offered = [i for i, c in enumerate(d.candidates) if c.get("path_m") is not None]
    if len(offered) < 2:
        return offered, "fewer_than_two_reachable"
    costs = [d.cost_m[i] for i in offered]
    if max(costs) - min(costs) <= BEST_WITHIN_M:
        return offered, "all_within_0.5m"
    return offered, ""


def shuffled(d: Decision, offered: list[int], seed: int) -> list[int]:
    """The order in which ``offered`` candidates are shown (numbered 0..): seeded by ``seed`` and the
    decision's id only, so every contender sees the same numbering and nothing of the costs."""
    key = int.from_bytes(hashlib.sha256(f"{seed}:{d.id}".encode()).digest()[:8], "little")
    perm = np.random.default_rng(key).permutation(len(offered))
    return [offered[int(j)] for j in perm]


def expected_random(d: Decision, offered: list[int]) -> float:
    least = min(d.cost_m[i] for i in offered)
    return float(np.mean([d.cost_m[i] - least for i in offered]))


def finite_or_none(x: float) -> float | None:
    return round(x, 4) if math.isfinite(x) else None


README = """# A vlmexplore decision set (format {fmt} version {version})

Every decision of {n_ep} exploration episodes of the privileged `rollout` reference, with how good
each answer would have been, in metres. Made with `vlmexplore decisions make` (vlmexplore {vv}),
preset `{preset}`, loop configuration `{hash}`; {n} decisions.

Command: `{command}`

Episodes (world, seed, decisions):
{episodes}

## Files
- `manifest.jsonl`: line 1 the header (format, version, config, episodes); then one line per
  decision, in episode order.
- `e/<episode>.xz`: the robot's occupancy maps, paths and frontier contours of the episode's
  decisions (raw little-endian arrays, xz-compressed; each decision line says where its lie).
- Frontier images: {images}

## What a decision line holds
`candidates` (goal, centroid, size, straight-line and path distance), `cost_m` (the distance a
copy of the episode drove, after taking that candidate and then the rollout's base policy, until
coverage reached `level`; a copy that never reached it costs its whole distance plus the least
cost of those that did), `regret_m` (cost minus the least cost), `best`, `chosen` (what the
recorded robot did), `kind` (a decision point, or a decision of the final sweep).
"""
