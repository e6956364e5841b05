"""World labels: a world is named the same in bench keys, reports and the oracle's JSON, however
``--world`` / ``--worlds`` spells it."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vlmexplore.commands.main import main
from vlmexplore.core.errors import UserError
from vlmexplore.eval.bench import expand_worlds
from vlmexplore.eval.metrics import Episode
from vlmexplore.worlds.catalogue import data_path
from vlmexplore.worlds.label import world_label


def write_map(folder: Path, name: str = "map", size_m: float = 4.0) -> Path:
    """A walled square room as a map_server map ``folder/name.yaml``."""
    folder.mkdir(parents=True, exist_ok=True)
    n = int(size_m / 0.05)
    img = np.full((n, n), 254, np.uint8)
    img[:3, :] = img[-3:, :] = img[:, :3] = img[:, -3:] = 0
    Image.fromarray(img).save(folder / f"{name}.pgm")
    yaml_path = folder / f"{name}.yaml"
    yaml_path.write_text(f"image: {name}.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                         "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return yaml_path


def test_a_map_is_labelled_the_same_however_its_path_is_spelled(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_map(tmp_path / "brsu-c069")
    monkeypatch.chdir(tmp_path)
    spellings = [str(path), "brsu-c069/map.yaml", "./brsu-c069/map.yaml", f"{tmp_path}/./brsu-c069/map.yaml",
                 "brsu-c069/../brsu-c069/map.yaml"]
    assert {world_label(s) for s in spellings} == {"brsu-c069"}
    monkeypatch.chdir(tmp_path / "brsu-c069")
    assert world_label("map.yaml") == "brsu-c069"  # named after its folder, not "map"
    assert world_label("other/depot.yaml") == "depot"


def test_catalogue_names_and_their_files_share_a_label() -> None:
    assert world_label("aws_small_house") == world_label(str(data_path("aws_small_house/map.yaml"))) == "aws_small_house"
    assert world_label("depot") == world_label(str(data_path("nav2/depot.yaml"))) == "depot"
    assert world_label("generated:office:7:25x18") == "generated-office-7-25x18"


def test_bench_labels_do_not_depend_on_the_spelling_of_worlds(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write_map(tmp_path / "maps" / "brsu-c069")
    write_map(tmp_path / "maps" / "nav2", "depot")
    monkeypatch.chdir(tmp_path)
    want = [("brsu-c069", str(tmp_path / "maps/brsu-c069/map.yaml")), ("depot", str(tmp_path / "maps/nav2/depot.yaml"))]
    for spelling in ("maps", "maps/", "./maps", str(tmp_path / "maps"), f"{tmp_path}/maps/",
                     "maps/brsu-c069/map.yaml,maps/nav2/depot.yaml",
                     f"{tmp_path}/maps/brsu-c069/map.yaml,maps/nav2/depot.yaml"):
        assert expand_worlds(spelling) == want, spelling
    assert expand_worlds("depot") == [("depot", "depot")]
    with pytest.raises(UserError, match="twice"):
        expand_worlds(f"maps/nav2/depot.yaml,{tmp_path}/maps/nav2/depot.yaml")


def test_two_maps_with_the_same_name_are_told_apart_by_their_folders(tmp_path: Path) -> None:
    write_map(tmp_path / "x", "room")
    write_map(tmp_path / "y", "room")
    write_map(tmp_path / "site1" / "lab")
    write_map(tmp_path / "site2" / "lab")
    assert [lab for lab, _ in expand_worlds(str(tmp_path))] == ["site1-lab", "site2-lab", "x-room", "y-room"]


def test_reports_label_episodes_without_a_bench_by_their_world(tmp_path: Path) -> None:
    path = write_map(tmp_path / "brsu-c069")
    ep = Episode(path=tmp_path, result={"world": str(path)}, trajectory=np.zeros((0, 4)), coverage=np.zeros((0, 2)))
    assert ep.world == "brsu-c069"
    ep.labels = {"world": "from-bench"}
    assert ep.world == "from-bench"


def test_the_oracle_json_uses_the_same_label(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_map(tmp_path / "brsu-c069")
    assert main(["oracle", "--world", os.path.relpath(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["world"] == "brsu-c069"
    labels = [lab for lab, _ in expand_worlds(str(path))]
    assert labels == [out["world"]]
