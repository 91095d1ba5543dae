"""Testbed mode end to end: `sans drive` against the emulator on loopback."""

import json
import math
import signal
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


def wait_listening(emu, endpoint: str, timeout_s: float = 60.0) -> None:
    """Waits until the emulator at `endpoint` accepts connections (its Python and Zenoh
    take seconds to start when the other checks share the cores), then a second more
    for it to declare its robots' publishers."""
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    deadline = time.monotonic() + timeout_s
    while True:
        assert emu.poll() is None, f"the emulator ended: {emu.communicate()[1]}"
        try:
            socket.create_connection((host, int(port)), timeout=0.5).close()
            break
        except OSError:
            assert time.monotonic() < deadline, f"the emulator did not listen on {endpoint} in {timeout_s} s"
            time.sleep(0.1)
    time.sleep(1)


def summary(p) -> dict:
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def test_the_swarm_finds_the_minimum_on_the_emulated_testbed_as_in_simulation(cli, tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    emu, log = emulator(endpoint, tmp_path, "--duration", "30")
    wait_listening(emu, endpoint)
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


STILL = ("--lag", "inf", "--pose-noise", "0", "--reading-noise", "0", "--drop", "0")


def drive_counts(line: str) -> dict[str, int]:
    """The counts of `sans drive`'s summary line, by name."""
    names = ["control steps", "stale robot-steps", "malformed", "unknown robot", "without attachment", "rejected",
             "replayed", "flooding", "commands held to the speed limit"]
    return {name: int(line.split(f" {name}")[0].split()[-1]) for name in names}


def moving_commands(log, robot: str) -> set[tuple[float, float, float]]:
    """The distinct commands a robot received other than a stop, after its first three
    (while the first poses and readings arrive, robot by robot, its neighbours differ)."""
    commands = [json.loads(l) for l in log.read_text().splitlines()]
    moving = [(c["vx"], c["vy"], c["wz"]) for c in commands if c["robot"] == robot and (c["vx"], c["vy"]) != (0.0, 0.0)]
    return set(moving[3:])


def still_drive(cli, tmp_path, name: str, scenario: str = SCENARIO, attack=None, *extra: str):
    """`sans drive` for 4 s against robots held still and seen exactly (every input the
    same at every step, so every step's commands are the same), with `attack` run
    against it meanwhile; the drive's summary line and the emulator's command log."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    folder = tmp_path / name
    folder.mkdir()
    emu, log = emulator(endpoint, folder, "--duration", "60", *STILL, *extra)
    wait_listening(emu, endpoint)
    stop = threading.Event()
    thread = threading.Thread(target=attack, args=(endpoint, stop)) if attack else None
    if thread:
        thread.start()
    try:
        done = cli("drive", scenario, "--endpoint", endpoint, "--duration", "4", "--out", str(folder / "drive"),
                   check=False)
    finally:
        stop.set()
        if thread:
            thread.join()
    assert done.returncode == 0, done.stderr
    # The drive has stopped every robot: the emulator ends on Ctrl-C, as a lab's would.
    emu.send_signal(signal.SIGINT)
    s = summary(emu)
    assert s["mismatched_bytes"] == 0 and s["unattached"] == 0
    return drive_counts(done.stdout.splitlines()[0]), log


def test_hostile_input_is_counted_and_dropped_and_changes_no_command(cli, tmp_path):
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

    forged = bytes(store.serialize_cdr(T["std_msgs/msg/Float64"](data=6.0), "std_msgs/msg/Float64"))

    def attack(endpoint, stop):
        config = zenoh.Config()
        config.insert_json5("mode", '"client"')
        config.insert_json5("connect/endpoints", json.dumps([endpoint]))
        config.insert_json5("scouting/multicast/enabled", "false")
        session = zenoh.open(config)
        k = 0
        attached = lambda: (k).to_bytes(8, "little") + time.time_ns().to_bytes(8, "little") + b"\x10" + bytes(16)
        while not stop.is_set():
            k += 1
            session.put(pose_key("r3"), b"\x00\x01\x00\x00garbage", attachment=attached())  # malformed
            session.put(pose_key("r9"), pose(0.0, 0.0, k), attachment=attached())  # no such robot
            session.put(pose_key("r3"), pose(math.nan, 1.0, k), attachment=attached())  # not finite
            session.put(pose_key("r3"), pose(1e9, 1.0, k), attachment=attached())  # absurd
            session.put(reading_key("r3"), b"\x00\x01", attachment=attached())  # cut short
            session.put(pose_key("r0"), pose(-3.5, -2.5, 1), attachment=attached())  # a replay of an old stamp
            for _ in range(40):  # a flood of poses for the dead robot
                session.put(pose_key("r3"), pose(2.0, 2.0, k), attachment=attached())
            for _ in range(40):  # forged readings without rmw_zenoh's attachment, which rmw_zenoh drops
                session.put(reading_key("r2"), forged)
            time.sleep(0.05)
        session.close()

    # Robot r3 is dead: it sends nothing, and only junk arrives in its name.
    quiet, quiet_log = still_drive(cli, tmp_path, "quiet", SCENARIO, None, "--silent", "r3")
    counts, log = still_drive(cli, tmp_path, "attacked", SCENARIO, attack, "--silent", "r3")
    assert all(counts[k] > 0 for k in ["malformed", "unknown robot", "without attachment", "rejected", "replayed",
                                        "flooding"]), counts
    assert all(quiet[k] == 0 for k in ["malformed", "unknown robot", "without attachment", "rejected", "flooding"]), quiet
    # The attacked robots' commands are the unattacked run's: nothing forged reached the
    # controller. Held still, each robot gets one command at every fresh step.
    for robot in ["r0", "r1", "r2"]:
        same = moving_commands(quiet_log, robot)
        assert len(same) == 1, (robot, same)
        assert moving_commands(log, robot) == same, robot
    # The dead robot was never commanded to move.
    assert moving_commands(log, "r3") == set() and moving_commands(quiet_log, "r3") == set()


def test_every_command_is_held_to_the_speed_limit(cli, tmp_path):
    # The scenario commands 0.3 m/s; a limit of 0.2 holds every fresh command to it.
    text = open(SCENARIO).read().replace("max_speed_mps = 0.35", "max_speed_mps = 0.2")
    limited = tmp_path / "limited.toml"
    limited.write_text(text.replace('"../fields/', f'"{ROOT}/fields/'))
    counts, log = still_drive(cli, tmp_path, "limited", str(limited))
    fresh = 4 * counts["control steps"] - counts["stale robot-steps"]
    assert counts["commands held to the speed limit"] == fresh > 0, counts
    commands = [json.loads(l) for l in log.read_text().splitlines()]
    speeds = [math.hypot(c["vx"], c["vy"]) for c in commands]
    assert max(speeds) <= 0.2 * (1 + 1e-12)
    assert sum(abs(v - 0.2) < 1e-12 for v in speeds) == fresh
    # Under the shipped limit (0.35, above the commanded 0.3) nothing is held.
    counts, _ = still_drive(cli, tmp_path, "unlimited")
    assert counts["commands held to the speed limit"] == 0 and counts["control steps"] == 41


def test_drive_gives_up_clearly_when_no_router_answers(cli, tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    started = time.monotonic()
    done = cli("drive", SCENARIO, "--endpoint", endpoint, "--wait", "1", "--out", str(tmp_path / "x"), check=False)
    assert done.returncode == 2, done.stderr
    assert f"no Zenoh router answered at {endpoint} within 1 s" in done.stderr
    assert time.monotonic() - started < 20
