"""The typed lines of decisions.jsonl: one serialisation, the keys the readers know."""

from __future__ import annotations

import json

import numpy as np

from vlmexplore.core.ports import Frontier
from vlmexplore.runner import events as ev
from vlmexplore.runner.record import EpisodeRecorder


def all_events() -> list[type[ev.Event]]:
    found = []
    todo = list(ev.Event.__subclasses__())
    while todo:
        cls = todo.pop()
        found.append(cls)
        todo.extend(cls.__subclasses__())
    return found


def test_every_event_has_its_own_name() -> None:
    names = [cls.NAME for cls in all_events()]
    assert all(names) and len(names) == len(set(names))
    assert {"nav", "blacklist_all", "dp_removed", "backtrack", "final_sweep", "sweep_unreachable",
            "sweep_not_worth", "blacklist", "stop", "stuck"} <= set(names)


def test_an_event_writes_its_name_first_its_fields_in_order_and_leaves_out_none() -> None:
    removed = ev.DecisionPointRemoved(point=[1.0, 2.0], t=3.0)
    assert list(removed.to_json().items()) == [("event", "dp_removed"), ("point", [1.0, 2.0]), ("t", 3.0)]
    failed = ev.DecisionPointRemoved(point=[1.0, 2.0], reason="no_path", t=3.0)
    assert list(failed.to_json()) == ["event", "point", "reason", "t"]


def test_a_decision_writes_the_selectors_part_only_where_a_selector_chose_and_its_record_last() -> None:
    f = Frontier(index=0, goal=(1.23456, 2.0), centroid=(1.2, 2.0), points=np.zeros((1, 2)), size=30,
                 distance_m=0.98765)
    single = ev.Decision(t=1.0, pose=[0.0, 0.0, 0.0], kind="single", candidates=[ev.Candidate.of(f).to_json()],
                         choice=0, reason="only_frontier", selector="none")
    assert list(single.to_json()) == ["t", "pose", "kind", "candidates", "choice", "reason", "selector"]
    assert single.to_json()["candidates"] == [{"index": 0, "goal": [1.235, 2.0], "size": 30, "distance_m": 0.988}]
    chosen = ev.Decision(t=1.0, pose=[0.0, 0.0, 0.0], kind="decision_point", candidates=[], choice=1, reason="vlm",
                         selector="vlm", latency_s=0.0, tokens_in=0, tokens_out=0, calls=1, fallback=False,
                         reasoning="", record={"privileged": True, "reason": "vlm:1"})
    out = chosen.to_json()
    assert out["latency_s"] == 0.0 and out["fallback"] is False and "path_distances" not in out
    assert list(out)[-1] == "privileged" and out["reason"] == "vlm:1"  # the record's keys win, written last


def test_the_recorder_writes_typed_lines_as_decisions_and_events(tmp_path) -> None:
    rec = EpisodeRecorder(out_dir=tmp_path)
    rec.open()
    rec.write(ev.BaselineDecision(method="tour", pose=[0.0, 0.0, 0.0], candidates=[], fields={"choice": 0}))
    rec.write(ev.Blacklisted(method="tour", point=[1.0, 1.0], reason="failed:no_path"))
    rec.close()
    lines = [json.loads(x) for x in (tmp_path / "decisions.jsonl").read_text().splitlines()]
    assert lines == [{"decision": 1, "method": "tour", "selector": "tour", "pose": [0.0, 0.0, 0.0], "candidates": [],
                      "choice": 0},
                     {"event": "blacklist", "method": "tour", "point": [1.0, 1.0], "reason": "failed:no_path"}]
    assert rec.decisions == 1
