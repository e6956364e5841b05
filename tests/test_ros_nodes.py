"""End to end over a real roscore on 127.0.0.1: the simulated robot node (``vlmexplore ros-sim``),
the explorer node (``vlmexplore ros``) and a marker checker, each a subprocess run with a
ROS-capable Python (rospy works only with Debian's /usr/bin/python3). Skipped when ROS 1 is not
installed (``.ci/system-packages`` installs it). Every process runs in its own process group and
is stopped at teardown; every wait is bounded.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import time
import xmlrpc.client
from pathlib import Path

import pytest

from fakes.procs import Procs, jsonl, wait_for
from vlmexplore.runner.episode import EpisodeSpec, run_episode

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
WORLD = "generated:apartment:1:10x10"
SPEEDUP = "20"
PROBE = ("import rospy, actionlib, tf2_ros, move_base_msgs.msg, visualization_msgs.msg, nav_msgs.msg, "
         "sensor_msgs.msg, vlmexplore.sim.robot, vlmexplore.ros.sim_node, vlmexplore.ros.explorer_node")


def _probe(cmd: list[str], env: dict[str, str] | None = None) -> bool:
    try:
        return subprocess.run([*cmd, "-c", PROBE], env=env, capture_output=True, timeout=120).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.fixture(scope="session")
def ros_python() -> tuple[str, dict[str, str]]:
    """(interpreter, extra env) that imports rospy and vlmexplore, or skip."""
    if shutil.which("roscore") is None:
        pytest.skip("roscore not installed (ROS 1: run .ci/system-packages as root)")
    system = Path("/usr/bin/python3")
    if not system.exists() or subprocess.run([str(system), "-c", "import rospy, actionlib, tf2_ros"],
                                             capture_output=True, timeout=60).returncode != 0:
        pytest.skip("rospy is not importable by /usr/bin/python3 (ROS 1: run .ci/system-packages as root)")
    venv_py = REPO / ".venv-ros" / "bin" / "python"
    if venv_py.exists() and _probe([str(venv_py)]):
        return str(venv_py), {}
    if not (REPO / ".venv-ros").exists():
        # The documented install: a venv from Debian's Python that sees the Debian ROS packages.
        try:
            subprocess.run([str(system), "-m", "venv", "--system-site-packages", str(REPO / ".venv-ros")],
                           check=True, capture_output=True, timeout=120)
            subprocess.run([str(venv_py), "-m", "pip", "install", "--quiet", "-e", str(REPO)], check=True,
                           capture_output=True, timeout=600)
        except (subprocess.CalledProcessError, subprocess.TimeoutExpired):
            pass
        if venv_py.exists() and _probe([str(venv_py)]):
            return str(venv_py), {}
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    if _probe([str(system)], env):
        return str(system), {"PYTHONPATH": str(REPO / "src")}
    pytest.skip("no Python here imports both rospy and vlmexplore (make .venv-ros as docs/ros.md says)")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def ros(tmp_path, ros_python):
    """A roscore on 127.0.0.1:<free port>, and a launcher for vlmexplore ROS nodes."""
    py, extra = ros_python
    port = _free_port()
    home = tmp_path / "ros_home"
    home.mkdir()
    env = {**os.environ, **extra, "ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_IP": "127.0.0.1",
           "ROS_HOME": str(home), "ROS_LOG_DIR": str(home / "log"), "PYTHONUNBUFFERED": "1"}
    env.pop("ROS_HOSTNAME", None)
    procs = Procs(tmp_path, env)
    core = procs.start("roscore", ["roscore", "-p", str(port)])
    def master_call(method: str, *args: str):
        with xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]) as master:
            return getattr(master, method)("/test", *args)

    deadline = time.monotonic() + 30
    while True:
        try:
            if master_call("getSystemState")[0] == 1:
                break
        except OSError:
            pass
        if core.poll() is not None or time.monotonic() > deadline:
            procs.stop_all()
            pytest.fail(f"roscore did not start:\n{procs.log('roscore')[-2000:]}")
        time.sleep(0.2)

    class Ros:
        tmp = tmp_path
        python = py

        @staticmethod
        def node(name: str, *args: str) -> subprocess.Popen:
            return procs.start(name, [py, "-m", "vlmexplore.commands.main", *args])

        @staticmethod
        def module(name: str, module: str, *args: str) -> subprocess.Popen:
            return procs.start(name, [py, "-m", module, *args])

        @staticmethod
        def snippet(name: str, code: str) -> subprocess.Popen:
            return procs.start(name, [py, "-c", code])

        log = staticmethod(procs.log)
        stop = staticmethod(procs.stop)
        wait_for = staticmethod(wait_for)
        wait_exit = staticmethod(procs.wait_exit)

        @staticmethod
        def topics() -> list[str]:
            try:
                return [t for t, _ in master_call("getPublishedTopics", "")[2]]
            except OSError:
                return []

    try:
        yield Ros
    finally:
        procs.stop_all()


def _start_sim(ros, out: Path, *extra: str) -> subprocess.Popen:
    sim = ros.node("sim", "ros-sim", "--world", WORLD, "--seed", "0", "--speedup", SPEEDUP, "--out", str(out),
                   *extra)
    ros.wait_for(lambda: "/clock" in ros.topics() and "/map" in ros.topics() or sim.poll() is not None, 60,
                 "the sim node's /map and /clock")
    assert sim.poll() is None, ros.log("sim")
    return sim


@pytest.mark.slow
def test_explores_a_world_over_ros_to_the_simulators_coverage(ros, tmp_path):
    ref = run_episode(EpisodeSpec(world=WORLD, seed=0), tmp_path / "ref")
    sim = _start_sim(ros, tmp_path / "sim")
    echo = ros.module("echo", "vlmexplore.ros.marker_echo", "--topic", "/vlmexplore_explorer/markers",
                      "--out", str(tmp_path / "received.jsonl"))
    ros.wait_for(lambda: (tmp_path / "received.jsonl").exists() or echo.poll() is not None, 30, "the marker echo")
    t0 = time.monotonic()
    explorer = ros.node("explorer", "ros", "--seed", "0", "--out", str(tmp_path / "ep"), "--return-to-start")
    rc = ros.wait_exit(explorer, 170)
    wall = time.monotonic() - t0
    log = ros.log("explorer")
    assert rc == 0, log[-3000:]
    time.sleep(1.0)  # let the last markers arrive
    ros.stop(echo)
    assert ros.stop(sim) is not None
    res = json.loads((tmp_path / "ep" / "result.json").read_text())
    simres = json.loads((tmp_path / "sim" / "sim_result.json").read_text())
    print(f"coverage ROS {simres['coverage']:.4f} vs simulator {ref['coverage']:.4f}; distance "
          f"{simres['distance_m']:.1f} vs {ref['distance_m']:.1f} m; {res['decisions']} vs {ref['decisions']} "
          f"decisions; explorer wall {wall:.0f} s for {res['ros_time_s']:.0f} s of ROS time")
    assert res["termination"] == "complete"
    assert simres["coverage"] >= ref["coverage"] - 0.03 and simres["coverage"] >= 0.9
    assert res["decisions"] >= 1 and simres["goals"]["received"] >= res["decisions"]
    # Returned to its start (within move_base's goal tolerance, plus a margin).
    assert res["returned_to_start"] is True
    sx, sy = simres["start"][:2]
    px, py = simres["pose"][:2]
    assert ((px - sx) ** 2 + (py - sy) ** 2) ** 0.5 < 0.5
    # The explorer's odometer (summed from TF) agrees with the simulator's true distance.
    assert abs(res["distance_m"] - simres["distance_m"]) < 0.1 * simres["distance_m"] + 0.5

    # Markers: for every decision, one array whose numbered labels are the decision's candidates
    # at their goal points and whose goal is the chosen one; the same arrays arrived on the wire.
    decisions = [d for d in jsonl(tmp_path / "ep" / "decisions.jsonl") if "kind" in d and "candidates" in d]
    published = jsonl(tmp_path / "ep" / "markers.jsonl")
    received = jsonl(tmp_path / "received.jsonl")
    assert len(decisions) == res["decisions"]
    by_decision = {m["decision"]: m for m in published if m["trigger"] == "decision"}
    assert sorted(by_decision) == [d["decision"] for d in decisions]
    for d in decisions:
        m = by_decision[d["decision"]]
        want = sorted(({"text": str(c["index"]), "xy": c["goal"]} for c in d["candidates"]),
                      key=lambda x: x["text"])
        assert m["labels"] == want
        assert m["goal"] == d["candidates"][d["choice"]]["goal"]
        assert m["caption"].startswith(f"decision {d['decision']}: chose {d['choice']} of {len(d['candidates'])}")
        assert f"decision {d['decision']} [{d['kind']}]" in log  # logged, too
    wire = {m["caption"]: m for m in received}
    for m in by_decision.values():
        got = wire.get(m["caption"])
        assert got is not None, f"not received: {m['caption']}"
        assert got["labels"] == m["labels"] and got["goal"] == m["goal"]
    # The blacklist shown after each navigation grows with the goals tried (reached or failed; a
    # drive that ended because its goal was seen on the way leaves it off: loop.stop_when_worthless).
    navs = [m for m in published if m["trigger"] == "nav"]
    tried = [e for e in jsonl(tmp_path / "ep" / "decisions.jsonl")
             if e.get("event") == "nav" and e["reason"] not in ("seen_on_the_way", "cancelled")]
    assert navs and len(navs[-1]["blacklist"]) >= len(tried) - 1


def test_wrong_map_topic_is_a_clear_bounded_failure(ros, tmp_path):
    _start_sim(ros, tmp_path / "sim")
    p = ros.node("explorer", "ros", "--map-topic", "/no_such_map", "--map-timeout", "3", "--out",
                 str(tmp_path / "ep"))
    rc = ros.wait_exit(p, 60)
    log = ros.log("explorer")
    assert rc == 2, log
    assert "no map received on /no_such_map in 3 s; is the mapper running? check ~map_topic" in log
    assert "Traceback" not in log


def test_missing_move_base_is_a_clear_bounded_failure(ros, tmp_path):
    _start_sim(ros, tmp_path / "sim")
    p = ros.node("explorer", "ros", "--move-base-action", "/nowhere/move_base", "--server-timeout", "3",
                 "--out", str(tmp_path / "ep"))
    rc = ros.wait_exit(p, 60)
    log = ros.log("explorer")
    assert rc == 2, log
    assert "move_base action server /nowhere/move_base not available after 3 s; is move_base running?" in log
    assert "Traceback" not in log


def test_a_move_base_that_rejects_goals_ends_the_run_with_a_clear_log(ros, tmp_path):
    sim = _start_sim(ros, tmp_path / "sim", "--goal-mode", "reject")
    p = ros.node("explorer", "ros", "--out", str(tmp_path / "ep"))
    rc = ros.wait_exit(p, 90)
    log = ros.log("explorer")
    ros.stop(sim)
    res = json.loads((tmp_path / "ep" / "result.json").read_text())
    assert rc == 1, log[-3000:]
    assert res["termination"] in ("rejected", "error")  # every goal rejected / too many in a row
    assert res["goals_rejected"] == res["goals_sent"] >= 1
    assert "move_base rejected the goal" in log and "goal_mode is 'reject'" in log
    assert "move_base rejected every goal" in log or "goals in a row" in log
    simres = json.loads((tmp_path / "sim" / "sim_result.json").read_text())
    assert simres["goals"]["rejected"] == res["goals_sent"] and simres["distance_m"] < 0.05


@pytest.mark.slow
def test_pause_resume_and_ctrl_c(ros, tmp_path):
    sim = _start_sim(ros, tmp_path / "sim")
    ep = tmp_path / "ep"
    p = ros.node("explorer", "ros", "--out", str(ep), "--start-paused")
    ros.wait_for(lambda: "paused: waiting for True" in ros.log("explorer") or p.poll() is not None, 60,
                 "the explorer to pause before its first goal")
    assert p.poll() is None, ros.log("explorer")
    time.sleep(2.0)  # paused: no goal goes out
    assert "navigation" not in ros.log("explorer")
    code = ("import rospy, std_msgs.msg as m, time; rospy.init_node('resumer');"
            "pub = rospy.Publisher('/vlmexplore_explorer/resume', m.Bool, queue_size=1, latch=True);"
            "time.sleep(1.0); pub.publish(m.Bool(True)); time.sleep(3.0)")
    resumer = ros.snippet("resumer", code)
    ros.wait_for(lambda: "navigation" in ros.log("explorer") or p.poll() is not None, 60,
                 "the first navigation after resuming")
    ros.stop(resumer)
    log = ros.log("explorer")
    assert "resumed" in log
    rc = ros.stop(p, timeout=30)  # Ctrl-C: outputs written, interrupted
    assert rc == 130, ros.log("explorer")[-3000:]
    res = json.loads((ep / "result.json").read_text())
    assert res["termination"] == "interrupted" and res["decisions"] >= 1
    assert (ep / "trajectory.csv").read_text().startswith("t,x,y,yaw\n")
    ros.stop(sim)
