"""A testbed emulator for `sans drive`: it stands in for a lab's Zenoh router and robots.

    python -m sans.testbed SCENARIO --endpoint tcp/127.0.0.1:7447 [--duration S]

It listens on the endpoint, announces each robot of the scenario's ``[testbed]`` table
as a ROS 2 node would under rmw_zenoh (liveliness tokens, topics keyed by domain, name,
type and type hash, 33-byte attachments), publishes each robot's
``geometry_msgs/msg/PoseStamped`` and ``std_msgs/msg/Float64`` reading, and moves each
robot by the body-frame ``geometry_msgs/msg/Twist`` it receives, through a first-order
lag, with noise on poses and readings and messages lost at random. A robot whose last
command is older than ``--watchdog`` seconds stops, as a real robot's firmware would;
a command without rmw_zenoh's attachment is dropped, as rmw_zenoh's subscription drops
it.

Messages are written and read by ``rosbags``' CDR serialiser (an implementation
independent of SANS's), or with ``--serializer rclpy`` by ROS 2's own (rclpy's, with
the type hashes of the installation's type descriptions): every command SANS sends is
decoded and encoded again, and the bytes are compared. It logs every command (JSON
lines, ``--log``) and prints a JSON summary on exit, with every liveliness token on the
graph. Nothing in SANS knows it is an emulator.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import xxhash
import zenoh

import sans

POSE = ("geometry_msgs/msg/PoseStamped", "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8")
FLOAT64 = ("std_msgs/msg/Float64", "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a")
TWIST = ("geometry_msgs/msg/Twist", "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a")
QOS = "::,10:,:,:,,"


def dds(name: str) -> str:
    pkg, kind, msg = name.split("/")
    return f"{pkg}::{kind}::dds_::{msg}_"


def topic_key(domain: int, topic: str, ty: tuple[str, str]) -> str:
    return f"{domain}/{topic.strip('/')}/{dds(ty[0])}/{ty[1]}"


def mangle(s: str) -> str:
    return s.replace("/", "%")


def token(
    domain: int, zid: str, node: int, entity: int, kind: str, name: str, topic: str = "", ty: tuple[str, str] = ("", "")
) -> str:
    head = f"@ros2_lv/{domain}/{zid}/{node}/{entity}/{kind}/%/%/{mangle(name)}"
    if kind == "NN":
        return head
    return f"{head}/{mangle(topic)}/{mangle(dds(ty[0]))}/{ty[1]}/{QOS}"


def gid(key: str) -> bytes:
    h = xxhash.xxh3_128_intdigest(key.encode())
    return (h & (2**64 - 1)).to_bytes(8, "little") + (h >> 64).to_bytes(8, "little")


def attachment(seq: int, gid_bytes: bytes) -> bytes:
    return seq.to_bytes(8, "little", signed=True) + time.time_ns().to_bytes(8, "little", signed=True) + b"\x10" + gid_bytes


class Robot:
    def __init__(self, name: str, x: float, y: float, heading: float):
        self.name = name
        self.x, self.y, self.heading = x, y, heading
        self.v = np.zeros(2)  # world-frame velocity
        self.w = 0.0
        self.command = (0.0, 0.0, 0.0)
        self.command_at = -math.inf


def robot_arguments(parser: argparse.ArgumentParser) -> None:
    """The robots' own options, shared by every stand-in for a lab (this one over Zenoh,
    ``examples/rclpy_robots.py`` over ROS 2 itself)."""
    parser.add_argument("scenario")
    parser.add_argument("--duration", type=float, default=math.inf, help="seconds to run (default: until Ctrl-C)")
    parser.add_argument("--rate", type=float, default=30.0, help="poses and readings per second")
    parser.add_argument("--pose-noise", type=float, default=0.005, help="motion capture noise, metres")
    parser.add_argument("--reading-noise", type=float, default=0.01, help="sensor noise, field units")
    parser.add_argument("--lag", type=float, default=0.3, help="the robots' velocity lag, seconds (inf: they never move)")
    parser.add_argument("--drop", type=float, default=0.05, help="share of messages lost")
    parser.add_argument("--watchdog", type=float, default=0.5, help="a robot stops when its last command is older")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--log", help="write every received command here, JSON lines")
    parser.add_argument("--silent", nargs="*", default=[], help="robots that publish nothing (a dead robot)")
    parser.add_argument("--die", nargs="*", default=[], metavar="NAME:SECONDS",
                        help="robots that fall silent that many seconds after the start (a robot that dies)")


#: The `[testbed]` topic templates' defaults, as the scenario reader has them.
DEFAULT_TOPICS = {"pose": "/{robot}/pose", "reading": "/{robot}/reading", "command": "/{robot}/cmd_vel"}


def testbed_topics(testbed: dict[str, Any]) -> dict[str, str]:
    """A `[testbed]` table's topic templates by kind (`pose`, `reading`, `command`),
    defaults filled in (`Scenario.to_dict()` gives the file's table as written)."""
    return {kind: str(testbed.get(f"{kind}_topic", default)) for kind, default in DEFAULT_TOPICS.items()}


class Fleet:
    """A scenario's ``[testbed]`` robots as a lab's stand-in simulates them: each starts
    where the scenario starts it, moves by the body-frame velocity it was last
    commanded through a first-order lag (stopping when its last command is older than
    the watchdog), and is seen with noise on its pose and reading."""

    def __init__(self, args: argparse.Namespace):
        scenario = sans.Scenario.load(args.scenario)
        tb = scenario.to_dict().get("testbed")
        if tb is None:
            raise SystemExit(f"{args.scenario}: no [testbed] table")
        self.args = args
        self.domain = int(tb.get("domain_id", 0))
        self.topics = testbed_topics(tb)
        start = sans.run(scenario.replace(duration_s=scenario.dt_s))
        self.field = scenario.field
        p0, h0 = start.positions[0], start.heading[0]
        self.robots = [Robot(n, float(p0[i][0]), float(p0[i][1]), float(h0[i])) for i, n in enumerate(tb["robots"])]
        self.rng = random.Random(args.seed)
        self.lock = threading.Lock()
        self.log = open(args.log, "w") if args.log else None
        self.start = time.monotonic()
        self.deaths = {name: float(at) for name, at in (d.rsplit(":", 1) for d in args.die)}
        self.commands = 0

    def topic(self, kind: str, i: int) -> str:
        return str(self.topics[kind]).replace("{robot}", self.robots[i].name)

    def command(self, i: int, cmd: tuple[float, float, float], **logged: Any) -> None:
        """Robot ``i`` received ``cmd`` (vx, vy, wz in its frame)."""
        with self.lock:
            self.commands += 1
            self.robots[i].command = cmd
            self.robots[i].command_at = time.monotonic()
            if self.log:
                self.log.write(json.dumps({"t": time.monotonic(), "robot": self.robots[i].name, "vx": cmd[0],
                                           "vy": cmd[1], "wz": cmd[2], **logged}) + "\n")

    def move(self, dt: float) -> None:
        """Every robot moves for ``dt`` seconds."""
        now = time.monotonic()
        a = 1.0 - math.exp(-dt / self.args.lag) if self.args.lag > 0 else 1.0
        with self.lock:
            for r in self.robots:
                vx, vy, wz = r.command if now - r.command_at <= self.args.watchdog else (0.0, 0.0, 0.0)
                c, s = math.cos(r.heading), math.sin(r.heading)
                target = np.array([c * vx - s * vy, s * vx + c * vy])
                r.v += a * (target - r.v)
                r.w += a * (wz - r.w)
                r.x += dt * r.v[0]
                r.y += dt * r.v[1]
                r.heading += dt * r.w

    def seen(self, i: int) -> tuple[float, float, float, float] | None:
        """Robot ``i``'s measured pose (x, y, heading) and reading, or None for a silent one."""
        r = self.robots[i]
        if r.name in self.args.silent or time.monotonic() - self.start >= self.deaths.get(r.name, math.inf):
            return None
        def noise(sd: float) -> float:
            return self.rng.gauss(0.0, sd) if sd > 0 else 0.0

        x, y = r.x + noise(self.args.pose_noise), r.y + noise(self.args.pose_noise)
        return x, y, r.heading, float(self.field.value(r.x, r.y)) + noise(self.args.reading_noise)

    def run(
        self,
        publish: Callable[[int, float, float, float, float, int], None],
        wait: Callable[[float], None] = time.sleep,
    ) -> None:
        """The robots' loop at ``--rate`` for ``--duration`` (or until Ctrl-C): each period
        they move, then each robot that is not silent has its pose (x, y, heading), its
        reading and the stamp (ns) handed to ``publish``; ``wait`` passes the rest of the
        period (a middleware's spin, or a sleep)."""
        dt = 1.0 / self.args.rate
        t0 = time.monotonic()
        k = 0
        try:
            while time.monotonic() - t0 < self.args.duration:
                k += 1
                self.move(dt)
                stamp = time.time_ns()
                for i in range(len(self.robots)):
                    seen = self.seen(i)
                    if seen is not None:
                        publish(i, *seen, stamp)
                wait(max(0.0, t0 + k * dt - time.monotonic()))
        except KeyboardInterrupt:
            pass

    def dropped(self) -> bool:
        """Whether the next message is lost."""
        return bool(self.rng.random() < self.args.drop)

    def count(self, stats: dict[str, int], key: str) -> None:
        """One more `key` in `stats`, under the fleet's lock (callbacks run on the
        middleware's threads)."""
        with self.lock:
            stats[key] += 1

    def summary(self, **stats: Any) -> str:
        """The run as JSON; the log is closed (a command arriving later is not logged)."""
        with self.lock:
            last = [list(r.command) for r in self.robots]
            positions = [[r.x, r.y] for r in self.robots]
            if self.log:
                self.log.close()
                self.log = None
            commands = self.commands
        return json.dumps(dict(stats, commands=commands, positions=positions, last_commands=last,
                               started_at=self.start))


class Serializer:
    """Writes and reads the three messages: ``rosbags``' CDR (an implementation
    independent of SANS's), or ``rclpy``'s own (``--serializer rclpy``: ROS 2 Jazzy's
    type support, with the type hashes of its type descriptions)."""

    def __init__(self, kind: str):
        self.kind = kind
        if kind == "rclpy":
            from geometry_msgs.msg import PoseStamped, Twist  # type: ignore[import-not-found, unused-ignore]
            from rclpy.serialization import (  # type: ignore[import-not-found, unused-ignore]
                deserialize_message,
                serialize_message,
            )
            from std_msgs.msg import Float64  # type: ignore[import-not-found, unused-ignore]

            self.types = {POSE[0]: PoseStamped, FLOAT64[0]: Float64, TWIST[0]: Twist}
            self._ser, self._de = serialize_message, deserialize_message
            self.hashes = {name: jazzy_hash(name) for name in self.types}
        else:
            from rosbags.typesys import Stores, get_typestore

            self.store = get_typestore(Stores.ROS2_JAZZY)
            self.hashes = {POSE[0]: POSE[1], FLOAT64[0]: FLOAT64[1], TWIST[0]: TWIST[1]}

    def pose(self, x: float, y: float, heading: float, stamp_ns: int) -> bytes:
        h = heading / 2.0
        if self.kind == "rclpy":
            m = self.types[POSE[0]]()
            m.header.stamp.sec, m.header.stamp.nanosec = stamp_ns // 10**9, stamp_ns % 10**9
            m.header.frame_id = "world"
            m.pose.position.x, m.pose.position.y = x, y
            m.pose.orientation.z, m.pose.orientation.w = math.sin(h), math.cos(h)
            return bytes(self._ser(m))
        T = self.store.types
        header = T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id="world")
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(h), w=math.cos(h)))
        return bytes(self.store.serialize_cdr(T[POSE[0]](header=header, pose=pose), POSE[0]))

    def reading(self, value: float) -> bytes:
        if self.kind == "rclpy":
            return bytes(self._ser(self.types[FLOAT64[0]](data=value)))
        return bytes(self.store.serialize_cdr(self.store.types[FLOAT64[0]](data=value), FLOAT64[0]))

    def twist(self, raw: bytes) -> tuple[tuple[float, float, float], bytes]:
        """A command's (vx, vy, wz) and the bytes this serialiser writes for it."""
        if self.kind == "rclpy":
            m: Any = self._de(raw, self.types[TWIST[0]])
            return (m.linear.x, m.linear.y, m.angular.z), bytes(self._ser(m))
        m = self.store.deserialize_cdr(raw, TWIST[0])
        return (m.linear.x, m.linear.y, m.angular.z), bytes(self.store.serialize_cdr(m, TWIST[0]))


def jazzy_hash(name: str) -> str:
    """A type's RIHS01 hash from its type description in the ROS 2 installation
    (``share/<package>/msg/<Type>.json``)."""
    pkg, _, msg = name.split("/")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        path = Path(prefix) / "share" / pkg / "msg" / f"{msg}.json"
        if path.is_file():
            hashes = json.loads(path.read_text())["type_hashes"]
            return str(next(h["hash_string"] for h in hashes if h["type_name"] == name))
    raise SystemExit(f"no type description of {name} under {prefixes}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sans.testbed", description=__doc__.splitlines()[0])
    robot_arguments(parser)
    parser.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="where to listen")
    parser.add_argument("--serializer", choices=["rosbags", "rclpy"], default="rosbags",
                        help="whose CDR writes and reads the messages (rclpy: ROS 2's own, with its type hashes)")
    args = parser.parse_args(argv)
    fleet = Fleet(args)
    codec = Serializer(args.serializer)
    typed = {name: (name, h) for name, h in codec.hashes.items()}
    pose_type, reading_type, twist_type = typed[POSE[0]], typed[FLOAT64[0]], typed[TWIST[0]]
    domain = fleet.domain
    stats = {"mismatched_bytes": 0, "undecodable": 0, "unattached": 0, "published": 0, "dropped": 0}

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps([args.endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    zid = str(session.zid())
    tokens, publishers, subscribers = [], [], []
    entity = 0
    for i, r in enumerate(fleet.robots):
        node = entity = entity + 1
        tokens.append(session.liveliness().declare_token(token(domain, zid, node, node, "NN", r.name)))
        pubs = {}
        for kind, ty in (("pose", pose_type), ("reading", reading_type)):
            entity += 1
            topic = fleet.topic(kind, i)
            key = token(domain, zid, node, entity, "MP", r.name, topic, ty)
            tokens.append(session.liveliness().declare_token(key))
            pubs[kind] = (session.declare_publisher(topic_key(domain, topic, ty)), gid(key))
        publishers.append(pubs)
        entity += 1
        topic = fleet.topic("command", i)
        tokens.append(session.liveliness().declare_token(token(domain, zid, node, entity, "MS", r.name, topic, twist_type)))

        def on_command(sample: zenoh.Sample, i: int = i) -> None:
            # As rmw_zenoh's subscription: a sample without its attachment is dropped.
            attached = sample.attachment
            if attached is None or len(bytes(attached.to_bytes())) != 33:
                fleet.count(stats, "unattached")
                return
            raw = bytes(sample.payload.to_bytes())
            try:
                cmd, again = codec.twist(raw)
            except Exception:  # noqa: BLE001 - anything undecodable is counted, not fatal
                fleet.count(stats, "undecodable")
                return
            if again != raw:
                fleet.count(stats, "mismatched_bytes")
            fleet.command(i, cmd, bytes=len(raw), attachment=bytes(attached.to_bytes()).hex())

        subscribers.append(session.declare_subscriber(topic_key(domain, topic, twist_type), on_command))

    # The graph as the robots see it: every liveliness token that appeared on it (SANS's
    # node and entities among them), kept in the summary.
    graph: set[str] = set()

    def on_token(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            graph.add(str(sample.key_expr))

    watcher = session.liveliness().declare_subscriber("@ros2_lv/**", on_token, history=True)
    seqs: dict[bytes, int] = {}

    def publish(pub: tuple[Any, bytes], payload: bytes) -> None:
        if fleet.dropped():
            fleet.count(stats, "dropped")
            return
        p, g = pub
        seqs[g] = seqs.get(g, 0) + 1
        p.put(payload, attachment=attachment(seqs[g], g))
        fleet.count(stats, "published")

    def publish_robot(i: int, x: float, y: float, heading: float, value: float, stamp: int) -> None:
        publish(publishers[i]["pose"], codec.pose(x, y, heading, stamp))
        publish(publishers[i]["reading"], codec.reading(value))

    try:
        fleet.run(publish_robot)
    finally:
        watcher.undeclare()  # type: ignore[no-untyped-call]
        with fleet.lock:
            counted = dict(stats)
        print(fleet.summary(**counted, graph=sorted(graph), hashes=codec.hashes), flush=True)
        session.close()  # type: ignore[no-untyped-call]
    return 0


if __name__ == "__main__":
    sys.exit(main())
