"""End to end over real DDS (Fast DDS on localhost): the simulator node (``vlmexplore ros2-sim``)
and the explorer node (``vlmexplore ros2``), each a subprocess of this interpreter. Each test runs
in its own ROS_DOMAIN_ID with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; every process runs in its
own process group and is stopped at teardown; every wait is bounded. Skipped where rclpy or the
generated interfaces are not installed (``pip install "vlmexplore[ros2]"``, then
``vlmexplore ros2-interfaces``; .ci/run does both).
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fakes.procs import Procs, jsonl, wait_for
from vlmexplore.runner.episode import EpisodeSpec, run_episode

pytestmark = [pytest.mark.ros2, pytest.mark.slow]  # each starts DDS processes: 25-75 s

WORLD = "generated:apartment:1:10x10"
SPEEDUP = "20"
SIM_TIME = ["-p", "use_sim_time:=true"]
PROBE = "import rclpy, rclpy.action, nav2_msgs.action, tf2_msgs.msg, visualization_msgs.msg"
_domains = itertools.count((os.getpid() * 7) % 60)


@pytest.fixture(scope="session")
def ros2_ready() -> None:
    res = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    if res.returncode != 0:
        why = (res.stderr.strip().splitlines() or ["?"])[-1]
        pytest.skip(f"ROS 2 not installed here ({why}): pip install \"vlmexplore[ros2]\", then vlmexplore "
                    "ros2-interfaces")


class Dds:
    """A launcher of vlmexplore ROS 2 nodes in one DDS domain of their own."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        src = str(Path(__file__).resolve().parents[1] / "src")
        env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "PYTHONUNBUFFERED": "1",
               "ROS_HOME": str(tmp / "ros_home"), "ROS_LOG_DIR": str(tmp / "ros_home" / "log"),
               "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
        env.pop("ROS_LOCALHOST_ONLY", None)
        self.procs = Procs(tmp, env)
        self.log, self.stop, self.wait_exit = self.procs.log, self.procs.stop, self.procs.wait_exit

    def node(self, name: str, domain: int, *args: str) -> subprocess.Popen:
        return self.procs.start(name, [sys.executable, "-m", "vlmexplore.commands.main", *args],
                                env={"ROS_DOMAIN_ID": str(domain)})

    def sim(self, name: str, domain: int, *extra: str) -> subprocess.Popen:
        p = self.node(name, domain, "ros2-sim", "--world", WORLD, "--seed", "0", "--speedup", SPEEDUP, "--out",
                      str(self.tmp / name), *extra)
        wait_for(lambda: "ros2-sim: " in self.log(name) or p.poll() is not None, 60, f"{name} to start")
        assert p.poll() is None, self.log(name)
        return p

    def explorer(self, name: str, domain: int, *args: str, ros_args: tuple[str, ...] = ()) -> subprocess.Popen:
        return self.node(name, domain, "ros2", "--seed", "0", "--out", str(self.tmp / name), *args,
                         "--ros-args", *SIM_TIME, *ros_args)

    def resume(self, name: str, domain: int) -> subprocess.Popen:
        """Publish True on explore/resume twice a second (as ``ros2 topic pub -r 2`` would) until stopped."""
        code = ("import rclpy, time; from std_msgs.msg import Bool; rclpy.init(); n = rclpy.create_node('resumer'); "
                "p = n.create_publisher(Bool, '/explore/resume', 10)\n"
                "while True: p.publish(Bool(data=True)); time.sleep(0.5)")
        return self.procs.start(name, [sys.executable, "-c", code], env={"ROS_DOMAIN_ID": str(domain)})


@pytest.fixture
def dds(tmp_path, ros2_ready):
    d = Dds(tmp_path)
    try:
        yield d
    finally:
        d.procs.stop_all()


def domain() -> int:
    return 1 + next(_domains) % 100


def result(path: Path) -> dict:
    return json.loads((path / "result.json").read_text())


EPISODE_FILES = ("config.yaml", "decisions.jsonl", "markers.jsonl", "trajectory.csv", "map.png", "result.json")


def test_explores_a_world_over_dds_to_the_simulators_coverage(dds, tmp_path):
    ref = run_episode(EpisodeSpec(world=WORLD, seed=0), tmp_path / "ref")
    d = domain()
    sim = dds.sim("sim", d)
    t0 = time.monotonic()
    explorer = dds.explorer("ep", d, "--return-to-start")
    rc = dds.wait_exit(explorer, 240)
    wall = time.monotonic() - t0
    log = dds.log("ep")
    assert rc == 0, log[-3000:]
    assert dds.stop(sim) is not None
    res, simres = result(tmp_path / "ep"), json.loads((tmp_path / "sim" / "sim_result.json").read_text())
    print(f"coverage ROS 2 {simres['coverage']:.4f} vs simulator {ref['coverage']:.4f}; distance "
          f"{simres['distance_m']:.1f} vs {ref['distance_m']:.1f} m; {res['decisions']} vs {ref['decisions']} "
          f"decisions; explorer wall {wall:.0f} s for {res['ros_time_s']:.0f} s of ROS time")
    assert res["termination"] == "complete" and res["world"] == "ros2"
    assert simres["coverage"] >= ref["coverage"] - 0.03 and simres["coverage"] >= 0.9
    assert "action server /navigate_to_pose connected" in log
    assert res["decisions"] >= 1 and simres["goals"]["received"] == res["goals_sent"] >= res["decisions"]
    assert res["returned_to_start"] is True  # within the navigator's goal tolerance, plus a margin
    (sx, sy), (px, py) = simres["start"][:2], simres["pose"][:2]
    assert ((px - sx) ** 2 + (py - sy) ** 2) ** 0.5 < 0.5
    assert abs(res["distance_m"] - simres["distance_m"]) < 0.1 * simres["distance_m"] + 0.5  # odometer from TF
    # One marker array per decision, numbering its candidates at their goal points; each decision logged.
    decisions = [e for e in jsonl(tmp_path / "ep" / "decisions.jsonl") if "kind" in e and "candidates" in e]
    by_decision = {m["decision"]: m for m in jsonl(tmp_path / "ep" / "markers.jsonl") if m["trigger"] == "decision"}
    assert sorted(by_decision) == [e["decision"] for e in decisions] and len(decisions) == res["decisions"]
    for e in decisions:
        assert by_decision[e["decision"]]["goal"] == e["candidates"][e["choice"]]["goal"]
        assert f"decision {e['decision']} [{e['kind']}]" in log


@pytest.mark.parametrize("interface, sig", [("topic", signal.SIGINT), ("action", signal.SIGTERM)],
                         ids=["goal_pose-ctrl_c", "action-sigterm"])
def test_pause_resume_then_a_signal_writes_every_file(dds, tmp_path, interface, sig):
    """Paused at the start, resumed on explore/resume, goals through the action or through goal_pose
    with the action's status topic (the path used where nav2_msgs is missing); then Ctrl-C or
    SIGTERM ends the run ``interrupted`` with every file written and the goal in flight cancelled."""
    d = domain()
    sim = dds.sim("sim", d)
    p = dds.explorer("ep", d, "--start-paused", ros_args=("-p", f"goal_interface:={interface}"))
    wait_for(lambda: "paused: waiting for True" in dds.log("ep") or p.poll() is not None, 90,
             "the explorer to pause before its first goal")
    assert p.poll() is None, dds.log("ep")
    time.sleep(2.0)  # paused: no goal goes out
    assert "navigation" not in dds.log("ep")
    assert json.loads((tmp_path / "sim" / "sim_result.json").read_text())["goals"]["received"] == 0
    resumer = dds.resume("resumer", d)
    wait_for(lambda: "navigation reached" in dds.log("ep") or p.poll() is not None, 90,
             "a goal reached after resuming")
    dds.stop(resumer)
    log = dds.log("ep")
    assert "resumed" in log and p.poll() is None, log[-3000:]
    if interface == "topic":
        assert "goals on goal_pose, followed on navigate_to_pose/_action/status" in log
    rc = dds.stop(p, timeout=30, sig=sig)
    assert rc == 130, dds.log("ep")[-3000:]
    ep = tmp_path / "ep"
    assert all((ep / name).exists() for name in EPISODE_FILES), sorted(x.name for x in ep.iterdir())
    res = result(ep)
    assert res["termination"] == "interrupted" and res["decisions"] >= 1
    assert (ep / "trajectory.csv").read_text().startswith("t,x,y,yaw\n")
    dds.stop(sim)
    goals = json.loads((tmp_path / "sim" / "sim_result.json").read_text())["goals"]
    assert goals["succeeded"] >= 1 and goals["received"] == res["goals_sent"]
    assert goals["received"] == goals["succeeded"] + goals["preempted"] + goals["aborted"]  # none left running


def test_setup_failures_and_failing_servers_end_with_one_line_and_a_bounded_exit(dds, tmp_path):
    d_reject, d_abort = domain(), domain()
    dds.sim("sim", d_reject, "--goal-mode", "reject")
    dds.sim("sim_abort", d_abort, "--goal-mode", "abort")
    t0 = time.monotonic()
    params = tmp_path / "explorer.yaml"  # parameters from a params file, as a launch file would pass them
    params.write_text("vlmexplore_explorer:\n  ros__parameters:\n    map_topic: /no_such_map\n    map_timeout_s: 3\n")
    no_map = dds.explorer("no_map", d_reject, ros_args=("--params-file", str(params)))
    no_server = dds.explorer("no_server", d_reject, ros_args=(
        "-p", "navigate_action:=/nowhere/navigate_to_pose", "-p", "server_timeout_s:=3"))
    rejected = dds.explorer("rejected", d_reject)
    aborted = dds.explorer("aborted", d_abort)
    assert dds.wait_exit(no_map, 90) == 2, dds.log("no_map")
    assert "no map received on /no_such_map in 3 s; is the mapper running? check the map_topic parameter" \
        in dds.log("no_map")
    assert dds.wait_exit(no_server, 90) == 2, dds.log("no_server")
    assert ("navigate_to_pose action server /nowhere/navigate_to_pose not available after 3 s; is navigate_to_pose "
            "running? check the navigate_action parameter") in dds.log("no_server")
    assert time.monotonic() - t0 < 90
    assert dds.wait_exit(rejected, 150) == 1, dds.log("rejected")[-3000:]
    log = dds.log("rejected")
    res = result(tmp_path / "rejected")
    assert res["termination"] in ("rejected", "error") and res["goals_rejected"] == res["goals_sent"] >= 1
    assert "navigate_to_pose rejected the goal" in log
    assert "navigate_to_pose rejected every goal" in log or "goals in a row" in log
    assert dds.wait_exit(aborted, 150) == 1, dds.log("aborted")[-3000:]
    log = dds.log("aborted")
    res = result(tmp_path / "aborted")
    assert res["goals_aborted"] == res["goals_sent"] >= 1 and res["termination"] in ("stuck", "error")
    assert "ended ABORTED: error_code 999: vlmexplore ros2-sim: goal_mode is 'abort' -> no_path" in log
    for name in ("no_map", "no_server", "rejected", "aborted"):
        assert "Traceback" not in dds.log(name), dds.log(name)
