"""Testbed mode end to end: `sans drive` against the emulator on loopback."""

import json
import math
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore

import sans
from conftest import ROOT

SCENARIO = str(ROOT / "scenarios" / "testbed_min.toml")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def emulator(endpoint, tmp_path, *extra):
    log = tmp_path / "commands.jsonl"
    p = subprocess.Popen(
        [sys.executable, "-m", "sans.testbed", SCENARIO, "--endpoint", endpoint, "--log", str(log), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return p, log


def summary(p) -> dict:
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def test_the_swarm_finds_the_minimum_on_the_emulated_testbed_as_in_simulation(cli, tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    emu, log = emulator(endpoint, tmp_path, "--duration", "30")
    time.sleep(2)
    out = tmp_path / "drive"
    done = cli("drive", SCENARIO, "--endpoint", endpoint, "--duration", "24", "--out", str(out), check=False)
    assert done.returncode == 0, done.stderr
    assert "241 control steps at 10 Hz" in done.stdout and "0 malformed" in done.stdout
    s = summary(emu)
    # SANS's bytes are rosbags' bytes, every command; the last ones stop every robot.
    assert s["commands"] >= 4 * 241 and s["mismatched_bytes"] == 0 and s["undecodable"] == 0
    assert all(c == [0.0, 0.0, 0.0] for c in s["last_commands"])
    # The swarm ends on the sink, as the same scenario does in simulation.
    real = json.loads((out / "metrics.json").read_text())["metrics"]
    sim = sans.run(SCENARIO).metrics
    assert real["success"] and sim["success"]
    assert real["steady_state_error"] < 0.05 and sim["steady_state_error"] < 0.05
    ends = np.array(s["positions"])
    assert np.linalg.norm(ends.mean(axis=0)) < 1.0, ends
    # The run folder is a run folder: samples.csv with the readings, run.mcap.
    csv = (out / "samples.csv").read_text().splitlines()
    assert csv[0].endswith("reading,working") and len(csv) == 1 + 4 * 241
    assert (out / "run.mcap").stat().st_size > 1000


def test_hostile_input_is_counted_and_dropped_and_moves_nothing(cli, tmp_path):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    # Robot r3 is dead: it sends nothing, and only junk arrives in its name.
    emu, log = emulator(endpoint, tmp_path, "--duration", "12", "--silent", "r3")
    time.sleep(2)
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    pose_hash = "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
    f64_hash = "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a"
    key = lambda robot, kind, ty, h: f"0/{robot}/{kind}/{ty}/{h}"
    pose_key = lambda r: key(r, "pose", "geometry_msgs::msg::dds_::PoseStamped_", pose_hash)
    reading_key = lambda r: key(r, "reading", "std_msgs::msg::dds_::Float64_", f64_hash)

    def pose(x, y, sec):
        header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=0), frame_id="world")
        p = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        return bytes(store.serialize_cdr(T["geometry_msgs/msg/PoseStamped"](header=header, pose=p), "geometry_msgs/msg/PoseStamped"))

    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    stop = threading.Event()

    def attack():
        k = 0
        while not stop.is_set():
            k += 1
            session.put(pose_key("r3"), b"\x00\x01\x00\x00garbage")  # malformed
            session.put(pose_key("r9"), pose(0.0, 0.0, k))  # no such robot
            session.put(pose_key("r3"), pose(math.nan, 1.0, k))  # not finite
            session.put(pose_key("r3"), pose(1e9, 1.0, k))  # absurd
            session.put(reading_key("r3"), b"\x00\x01")  # cut short
            session.put(pose_key("r0"), pose(-3.5, -2.5, 1))  # a replay of an old stamp
            for _ in range(40):  # a flood
                session.put(reading_key("r2"), bytes(store.serialize_cdr(T["std_msgs/msg/Float64"](data=6.0), "std_msgs/msg/Float64")))
            time.sleep(0.05)

    t = threading.Thread(target=attack)
    t.start()
    try:
        out = tmp_path / "drive"
        done = cli("drive", SCENARIO, "--endpoint", endpoint, "--duration", "6", "--out", str(out), check=False)
    finally:
        stop.set()
        t.join()
        session.close()
    assert done.returncode == 0, done.stderr
    line = done.stdout.splitlines()[0]
    counts = {name: int(line.split(f" {name}")[0].split()[-1]) for name in ["malformed", "unknown robot", "rejected", "replayed", "flooding"]}
    assert all(v > 0 for v in counts.values()), line
    s = summary(emu)
    assert s["mismatched_bytes"] == 0
    # The dead robot was never commanded to move; the others were.
    commands = [json.loads(l) for l in log.read_text().splitlines()]
    r3 = [c for c in commands if c["robot"] == "r3"]
    assert r3 and all(c["vx"] == 0.0 and c["vy"] == 0.0 and c["wz"] == 0.0 for c in r3)
    assert any(c["vx"] != 0.0 for c in commands if c["robot"] == "r0")


def test_drive_gives_up_clearly_when_no_router_answers(cli, tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    started = time.monotonic()
    done = cli("drive", SCENARIO, "--endpoint", endpoint, "--wait", "1", "--out", str(tmp_path / "x"), check=False)
    assert done.returncode == 2, done.stderr
    assert f"no Zenoh router answered at {endpoint} within 1 s" in done.stderr
    assert time.monotonic() - started < 20
