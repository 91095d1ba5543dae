"""A testbed emulator for `sans drive`: it stands in for a lab's Zenoh router and robots.

    python -m sans.testbed SCENARIO --endpoint tcp/127.0.0.1:7447 [--duration S]

It listens on the endpoint, announces each robot of the scenario's ``[testbed]`` table
as a ROS 2 node would under rmw_zenoh (liveliness tokens, topics keyed by domain, name,
type and type hash, 33-byte attachments), publishes each robot's
``geometry_msgs/msg/PoseStamped`` and ``std_msgs/msg/Float64`` reading, and moves each
robot by the body-frame ``geometry_msgs/msg/Twist`` it receives, through a first-order
lag, with noise on poses and readings and messages lost at random. A robot whose last
command is older than ``--watchdog`` seconds stops, as a real robot's firmware would.

Messages are written and read by ``rosbags``' CDR serialiser (an implementation
independent of SANS's): every command SANS sends is decoded and encoded again, and the
bytes are compared. It logs every command (JSON lines, ``--log``) and prints a JSON
summary on exit. Nothing in SANS knows it is an emulator.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import threading
import time
from typing import Any

import numpy as np
import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sans.testbed", description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="where to listen")
    parser.add_argument("--duration", type=float, default=math.inf, help="seconds to run (default: until Ctrl-C)")
    parser.add_argument("--rate", type=float, default=30.0, help="poses and readings per second")
    parser.add_argument("--pose-noise", type=float, default=0.005, help="motion capture noise, metres")
    parser.add_argument("--reading-noise", type=float, default=0.01, help="sensor noise, field units")
    parser.add_argument("--lag", type=float, default=0.3, help="the robots' velocity lag, seconds")
    parser.add_argument("--drop", type=float, default=0.05, help="share of messages lost")
    parser.add_argument("--watchdog", type=float, default=0.5, help="a robot stops when its last command is older")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--log", help="write every received command here, JSON lines")
    parser.add_argument("--silent", nargs="*", default=[], help="robots that publish nothing (a dead robot)")
    args = parser.parse_args(argv)

    scenario = sans.Scenario.load(args.scenario)
    d = scenario.to_dict()
    tb = d.get("testbed")
    if tb is None:
        print(f"{args.scenario}: no [testbed] table", file=sys.stderr)
        return 2
    domain = int(tb.get("domain_id", 0))
    names = list(tb["robots"])
    topics = {k: tb.get(f"{k}_topic", default) for k, default in
              [("pose", "/{robot}/pose"), ("reading", "/{robot}/reading"), ("command", "/{robot}/cmd_vel")]}
    start = sans.run(scenario.replace(duration_s=scenario.dt_s))
    field = scenario.field
    p0, h0 = start.positions[0], start.heading[0]
    robots = [Robot(n, float(p0[i][0]), float(p0[i][1]), float(h0[i])) for i, n in enumerate(names)]
    rng = random.Random(args.seed)
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    log = open(args.log, "w") if args.log else None
    stats = {"commands": 0, "mismatched_bytes": 0, "undecodable": 0, "published": 0, "dropped": 0}
    lock = threading.Lock()

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps([args.endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    zid = str(session.zid())
    tokens, publishers, subscribers = [], [], []
    entity = 0
    for i, r in enumerate(robots):
        node = entity = entity + 1
        tokens.append(session.liveliness().declare_token(token(domain, zid, node, node, "NN", r.name)))
        pubs = {}
        for kind, ty in (("pose", POSE), ("reading", FLOAT64)):
            entity += 1
            topic = topics[kind].replace("{robot}", r.name)
            key = token(domain, zid, node, entity, "MP", r.name, topic, ty)
            tokens.append(session.liveliness().declare_token(key))
            pubs[kind] = (session.declare_publisher(topic_key(domain, topic, ty)), gid(key))
        publishers.append(pubs)
        entity += 1
        topic = topics["command"].replace("{robot}", r.name)
        tokens.append(session.liveliness().declare_token(token(domain, zid, node, entity, "MS", r.name, topic, TWIST)))

        def on_command(sample: zenoh.Sample, i: int = i) -> None:
            raw = bytes(sample.payload.to_bytes())
            try:
                msg: Any = store.deserialize_cdr(raw, TWIST[0])
            except Exception:  # noqa: BLE001 - anything undecodable is counted, not fatal
                with lock:
                    stats["undecodable"] += 1
                return
            again = bytes(store.serialize_cdr(msg, TWIST[0]))
            cmd = (msg.linear.x, msg.linear.y, msg.angular.z)
            with lock:
                stats["commands"] += 1
                stats["mismatched_bytes"] += int(again != raw)
                robots[i].command = cmd
                robots[i].command_at = time.monotonic()
                if log:
                    log.write(json.dumps({"t": time.monotonic(), "robot": robots[i].name, "vx": cmd[0], "vy": cmd[1],
                                          "wz": cmd[2], "bytes": len(raw), "attachment": sample.attachment is not None}) + "\n")

        subscribers.append(session.declare_subscriber(topic_key(domain, topic, TWIST), on_command))

    seqs: dict[bytes, int] = {}

    def publish(pub: tuple[Any, bytes], payload: bytes) -> None:
        if rng.random() < args.drop:
            stats["dropped"] += 1
            return
        p, g = pub
        seqs[g] = seqs.get(g, 0) + 1
        p.put(payload, attachment=attachment(seqs[g], g))
        stats["published"] += 1

    dt = 1.0 / args.rate
    t0 = time.monotonic()
    try:
        k = 0
        while time.monotonic() - t0 < args.duration:
            k += 1
            now = time.monotonic()
            with lock:
                for r in robots:
                    vx, vy, wz = r.command if now - r.command_at <= args.watchdog else (0.0, 0.0, 0.0)
                    c, s = math.cos(r.heading), math.sin(r.heading)
                    target = np.array([c * vx - s * vy, s * vx + c * vy])
                    a = 1.0 - math.exp(-dt / args.lag) if args.lag > 0 else 1.0
                    r.v += a * (target - r.v)
                    r.w += a * (wz - r.w)
                    r.x += dt * r.v[0]
                    r.y += dt * r.v[1]
                    r.heading += dt * r.w
            stamp = time.time_ns()
            for r, pubs in zip(robots, publishers):
                if r.name in args.silent:
                    continue
                x = r.x + rng.gauss(0.0, args.pose_noise)
                y = r.y + rng.gauss(0.0, args.pose_noise)
                h = r.heading / 2.0
                header = T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="world")
                pose = T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(h), w=math.cos(h)))
                publish(pubs["pose"], bytes(store.serialize_cdr(T[POSE[0]](header=header, pose=pose), POSE[0])))
                value = float(field.value(r.x, r.y)) + rng.gauss(0.0, args.reading_noise)
                publish(pubs["reading"], bytes(store.serialize_cdr(T[FLOAT64[0]](data=value), FLOAT64[0])))
            time.sleep(max(0.0, t0 + k * dt - time.monotonic()))
    except KeyboardInterrupt:
        pass
    finally:
        with lock:
            last = [list(r.command) for r in robots]
        summary = dict(stats, positions=[[r.x, r.y] for r in robots], last_commands=last)
        print(json.dumps(summary), flush=True)
        if log:
            log.close()
        session.close()  # type: ignore[no-untyped-call]
    return 0


if __name__ == "__main__":
    sys.exit(main())
