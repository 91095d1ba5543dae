"""Testbed mode against ROS 2 Jazzy itself: its Python client (rclpy), its default
middleware (Fast DDS) and its type descriptions, installed from pip into this venv by
scripts/test.sh.

- `python -m sans.ros2` drives robots written as real rclpy nodes
  (examples/rclpy_robots.py) to the minimum, as the same scenario does in simulation,
  and keeps the safety rules of `sans drive`;
- SANS's Zenoh wire (`sans drive`) is held against Jazzy: its keys carry the type hashes
  of Jazzy's type descriptions, every message it writes or reads is rclpy's own CDR,
  and its liveliness tokens and attachments are laid out as rmw_zenoh lays them.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import xxhash

import sans
from sans.testbed import jazzy_hash

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = str(ROOT / "scenarios" / "testbed_min.toml")
ROBOTS = [str(ROOT / "examples" / "rclpy_robots.py")]
NODE = ["-m", "sans.ros2"]
TYPES = ["geometry_msgs/msg/PoseStamped", "std_msgs/msg/Float64", "geometry_msgs/msg/Twist"]


@pytest.fixture(autouse=True)
def at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


DOMAINS = itertools.count(41)


@pytest.fixture
def domain(monkeypatch):
    """A ROS domain of the test's own, on loopback only, over Fast DDS."""
    d = next(DOMAINS)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(d))
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    return d


def python(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def finished(p: subprocess.Popen, timeout: float = 90) -> tuple[str, str]:
    out, err = p.communicate(timeout=timeout)
    assert p.returncode == 0, f"exit {p.returncode}\n{out}\n{err}"
    return out, err


def sim_with_dead(robot: int, at_s: float) -> dict:
    """The scenario's own simulation with `robot` falling silent at `at_s`."""
    s = sans.Scenario.load(SCENARIO).replace(**{"failures.scheduled": [{"robot": robot, "at_s": at_s, "mode": "silent"}]})
    return sans.run(s).metrics


def test_the_node_drives_rclpy_robots_to_the_minimum_as_the_simulation_does(domain, tmp_path):
    # Four robots as rclpy nodes with a velocity lag, noise and lost messages; r3 dies
    # 12 s after they start, 10 s into the drive (it sends nothing more).
    log = tmp_path / "commands.jsonl"
    robots = python(*ROBOTS, SCENARIO, "--duration", "32", "--die", "r3:12", "--log", str(log))
    ready(robots)
    out = tmp_path / "run"
    node = python(*NODE, SCENARIO, "--duration", "24", "--out", str(out))
    stdout, _ = finished(node)
    summary = json.loads(finished(robots)[0].strip().splitlines()[-1])
    line = stdout.splitlines()[0]
    assert "241 control steps at 10 Hz on ROS 2 (rmw_fastrtps_cpp)" in line, stdout
    # The run folder's `working`: r3 worked, then (from its death and half a second of
    # timeout) not; the others almost always (but for the first steps, before the
    # middleware matched the topics). The summary counts the same stale robot-steps.
    samples = [r.split(",") for r in (out / "samples.csv").read_text().splitlines()[1:]]
    working = {r: [row[8] == "1" for row in samples if row[1] == str(r)] for r in range(4)}
    stale = int(line.split(" stale robot-steps")[0].split()[-1])
    assert stale == sum(w.count(False) for w in working.values()), line
    # Each robot fresh from its first fresh step on (the middleware matches the topics
    # within the first seconds), but r3 from its death.
    first = [w.index(True) for w in working.values()]
    assert max(first) <= 40, f"first fresh steps {first}"
    died = max(k for k, w in enumerate(working[3]) if w) + 1
    assert 50 <= died <= 140 and not any(working[3][died:]), f"r3 stopped working at step {died}"
    assert all(working[3][first[3] : died]), "r3 worked until it died"
    assert all(working[r][first[r] :].count(False) <= 10 for r in range(3)), line
    # The three left end on the sink, as the simulation with r3 failing then does.
    real = json.loads((out / "metrics.json").read_text())["metrics"]
    sim = sim_with_dead(3, died * 0.1)
    assert real["success"] and sim["success"], (real, sim)
    # The simulation settles within 0.05 of the sink's 5 (0.007-0.011 measured here, by
    # when r3 fails); the robots, with their lag, noisy poses and readings and lost
    # messages, within 0.2 (up to 0.056 measured here).
    assert sim["steady_state_error"] < 0.05 and real["steady_state_error"] < 0.2, (real, sim)
    ends = np.array(summary["positions"][:3])
    assert np.linalg.norm(ends.mean(axis=0)) < 1.0, ends
    # Every robot's last command is a stop; once dead (stale) r3 was told only to stop.
    assert all(c == [0.0, 0.0, 0.0] for c in summary["last_commands"])
    commands = [json.loads(l) for l in log.read_text().splitlines()]
    r3 = [c for c in commands if c["robot"] == "r3"]
    # Its death, 12 s after the robots started, on the clock they share with the node:
    # within the timeout and a step or two, it was told only to stop.
    dead_at = summary["started_at"] + 12.0 + 0.5 + 0.3
    assert any((c["vx"], c["vy"]) != (0.0, 0.0) for c in r3), "r3 was driven while it lived"
    assert all((c["vx"], c["vy"]) == (0.0, 0.0) for c in r3 if c["t"] > dead_at), "r3 was driven after it died"
    # The run folder is sans drive's: samples.csv with the readings, run.mcap.
    csv = (out / "samples.csv").read_text().splitlines()
    assert csv[0] == "t_s,robot,x_m,y_m,heading_rad,value,bearing_rad,reading,working" and len(csv) == 1 + 4 * 241
    assert (out / "run.mcap").stat().st_size > 1000 and (out / "scenario.toml").is_file()


def ready(robots: subprocess.Popen) -> None:
    """Waits for the robots' `ready` (their nodes up and publishing), however long their
    start takes (imports, the start positions' simulation)."""
    line = robots.stdout.readline()
    assert line.strip() == "ready", line + robots.stderr.read()


def still_robots(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, Path]:
    """The robots, held still and seen exactly: every input the same at every step."""
    log = tmp_path / "commands.jsonl"
    args = ["--lag", "inf", "--pose-noise", "0", "--reading-noise", "0", "--drop", "0", "--log", str(log), *extra]
    return python(*ROBOTS, SCENARIO, *args), log


def test_the_node_holds_the_speed_limit_drops_hostile_input_and_stops_on_a_signal(domain, tmp_path):
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64

    # A limit below the commanded 0.3 m/s: every fresh command is held to it.
    text = Path(SCENARIO).read_text().replace("max_speed_mps = 0.35", "max_speed_mps = 0.2")
    limited = tmp_path / "limited.toml"
    limited.write_text(text.replace('"../fields/', f'"{ROOT}/fields/'))
    robots, log = still_robots(tmp_path, "--duration", "20")
    ready(robots)
    rclpy.init()
    attacker = rclpy.create_node("attacker")
    pose_pub = attacker.create_publisher(PoseStamped, "/r0/pose", 10)
    flood_pub = attacker.create_publisher(Float64, "/r2/reading", 10)
    stop = threading.Event()

    def attack() -> None:
        while not stop.is_set():
            bad = PoseStamped()
            bad.pose.position.x = math.nan  # not finite
            pose_pub.publish(bad)
            old = PoseStamped()
            old.header.stamp.sec = 1  # a replay of an old stamp
            old.pose.orientation.w = 1.0
            pose_pub.publish(old)
            for _ in range(40):  # a flood
                flood_pub.publish(Float64(data=6.0))
            time.sleep(0.05)

    thread = threading.Thread(target=attack)
    thread.start()
    out = tmp_path / "run"
    node = python(*NODE, str(limited), "--duration", "60", "--out", str(out))
    try:
        time.sleep(8)
        node.send_signal(signal.SIGINT)
        stdout, _ = finished(node)
    finally:
        stop.set()
        thread.join()
        attacker.destroy_node()
        rclpy.shutdown()
    robots.send_signal(signal.SIGINT)
    summary = json.loads(finished(robots)[0].strip().splitlines()[-1])
    line = stdout.splitlines()[0]
    assert "(stopped by a signal)" in line, line
    counts = {k: int(line.split(f" {k}")[0].split()[-1]) for k in ["rejected", "replayed", "flooding"]}
    assert all(v > 0 for v in counts.values()), line
    steps = int(line.split(" control steps")[0].split()[-1])
    stale = int(line.split(" stale robot-steps")[0].split()[-1])
    held = int(line.split(" commands held")[0].split()[-1])
    assert held == 4 * steps - stale and held > 0, line
    commands = [json.loads(l) for l in log.read_text().splitlines()]
    speeds = [math.hypot(c["vx"], c["vy"]) for c in commands]
    assert max(speeds) <= 0.2 * (1 + 1e-12) and sum(abs(s - 0.2) < 1e-12 for s in speeds) >= held * 0.9
    # Stopped on the signal: every robot's last command is zero, the run folder written.
    assert all(c == [0.0, 0.0, 0.0] for c in summary["last_commands"])
    assert (out / "metrics.json").is_file() and len((out / "samples.csv").read_text().splitlines()) == 1 + 4 * steps


def test_the_node_without_a_testbed_table_or_with_a_bad_flag_is_refused(domain):
    for args, want in [
        (["scenarios/goto.toml"], "no [testbed] table"),
        ([SCENARIO, "--duration", "-1"], "--duration must be a number greater than 0"),
        ([SCENARIO, "--rate", "0"], "--rate must be a number greater than 0"),
    ]:
        p = subprocess.run([sys.executable, *NODE, *args], capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and want in p.stderr, (args, p.stderr)


# --- SANS's Zenoh wire against Jazzy's own packages -------------------------------------


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_type_hashes_sans_uses_are_jazzys():
    from sans import testbed

    for name, (ours, h) in zip(TYPES, [testbed.POSE, testbed.FLOAT64, testbed.TWIST]):
        assert ours == name
        assert h == jazzy_hash(name), name
    # And the Rust side's, as its source declares them.
    rust = (ROOT / "crates" / "sans-testbed" / "src" / "ros.rs").read_text()
    for name in TYPES:
        block = rust[rust.index(f'name: "{name}"') :]
        assert f'hash: "{jazzy_hash(name)}"' in block.split("};")[0], name


def test_sans_drive_speaks_jazzys_bytes_keys_tokens_and_attachments(tmp_path):
    # The emulator writes and reads with rclpy's serialisation and keys its topics with
    # the hashes of Jazzy's type descriptions: a command reaches it only if SANS's key
    # has Jazzy's hash, and each is compared byte for byte with rclpy's re-serialisation.
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    log = tmp_path / "commands.jsonl"
    emu = python("-m", "sans.testbed", SCENARIO, "--endpoint", endpoint, "--serializer", "rclpy", "--duration", "12",
                 "--lag", "inf", "--pose-noise", "0", "--reading-noise", "0", "--drop", "0", "--log", str(log),
                 env=dict(os.environ, AMENT_PREFIX_PATH=sys.prefix))
    # Until it listens (rclpy's import takes seconds when the other checks share the
    # cores), then a second for its publishers.
    port, deadline = int(endpoint.rsplit(":", 1)[1]), time.monotonic() + 60
    while emu.poll() is None and time.monotonic() < deadline:
        with socket.socket() as probe:
            if probe.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.1)
    time.sleep(1)
    out = tmp_path / "drive"
    drive = subprocess.run([os.environ["SANS_BIN"], "drive", SCENARIO, "--endpoint", endpoint, "--duration", "3",
                            "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert drive.returncode == 0, drive.stderr
    s = json.loads(finished(emu)[0].strip().splitlines()[-1])
    assert s["hashes"] == {name: jazzy_hash(name) for name in TYPES}
    assert s["commands"] >= 4 * 31 and s["mismatched_bytes"] == 0 and s["undecodable"] == 0 and s["unattached"] == 0
    # Every pose and reading rclpy wrote, SANS read exactly: the robots stand still and
    # are seen without noise, so samples.csv holds their start and their field value.
    rows = [r.split(",") for r in (out / "samples.csv").read_text().splitlines()[1:]]
    field = sans.Scenario.load(SCENARIO).field
    fresh = [r for r in rows if r[8] == "1"]
    assert len(fresh) >= 4 * 25
    for r in fresh:
        x, y = s["positions"][int(r[1])]
        assert (float(r[2]), float(r[3])) == (x, y) and float(r[7]) == float(field.value(x, y)), r
    # The attachments: per publisher, sequence numbers 1, 2, 3, ... (rmw_zenoh counts
    # each publisher's own), the timestamp in ns, then 0x10 and the publisher's GID,
    # XXH3-128 of its liveliness token.
    graph = s["graph"]
    commands = [json.loads(l) for l in log.read_text().splitlines()]
    for robot in ["r0", "r1", "r2", "r3"]:
        mine = [bytes.fromhex(c["attachment"]) for c in commands if c["robot"] == robot]
        seqs = [int.from_bytes(a[:8], "little", signed=True) for a in mine]
        assert seqs == list(range(1, len(seqs) + 1)), (robot, seqs[:10])
        stamps = [int.from_bytes(a[8:16], "little", signed=True) for a in mine]
        assert all(abs(t - time.time_ns()) < 120e9 for t in stamps)
        token = next(t for t in graph if "/MP/" in t and f"/%{robot}%cmd_vel/" in t)
        g = xxhash.xxh3_128_intdigest(token.encode())
        gid = (g & (2**64 - 1)).to_bytes(8, "little") + (g >> 64).to_bytes(8, "little")
        assert all(a[16] == 0x10 and a[17:] == gid for a in mine), robot
    # The tokens of SANS's node, laid out as rmw_zenoh's design document's examples:
    # @ros2_lv/<domain>/<zid>/<node>/<node>/NN/%/%/<name>, then each entity with its
    # topic, its DDS type, Jazzy's hash and the QoS (reliable, volatile, keep last 10).
    node = [t for t in graph if t.endswith("/NN/%/%/sans_drive")]
    assert len(node) == 1
    zid = node[0].split("/")[2]
    assert node[0] == f"@ros2_lv/0/{zid}/0/0/NN/%/%/sans_drive"
    ours = [t for t in graph if t.split("/")[2] == zid and t != node[0]]
    assert len(ours) == 4 * 3
    dds = {"geometry_msgs/msg/Twist": "geometry_msgs::msg::dds_::Twist_",
           "geometry_msgs/msg/PoseStamped": "geometry_msgs::msg::dds_::PoseStamped_",
           "std_msgs/msg/Float64": "std_msgs::msg::dds_::Float64_"}
    want = set()
    entity = 1
    for r in ["r0", "r1", "r2", "r3"]:
        for kind, topic, ty in [("MP", "cmd_vel", TYPES[2]), ("MS", "pose", TYPES[0]), ("MS", "reading", TYPES[1])]:
            want.add(f"@ros2_lv/0/{zid}/0/{entity}/{kind}/%/%/sans_drive/%{r}%{topic}/{dds[ty]}/{jazzy_hash(ty)}/::,10:,:,:,,")
            entity += 1
    assert set(ours) == want
