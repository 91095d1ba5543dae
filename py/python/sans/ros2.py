"""Testbed mode as a ROS 2 node: a scenario's behaviours drive its ``[testbed]`` robots
through rclpy, on whatever middleware the lab's ROS 2 runs (Fast DDS, Jazzy's default;
Cyclone DDS; rmw_zenoh).

    python -m sans.ros2 SCENARIO [--duration S] [--rate HZ] [--out DIR] [--force]

It is ``sans drive`` for labs that do not run Zenoh: the same controller
(``sans.Controller``), the same ``[testbed]`` table and topics (each robot's
``geometry_msgs/msg/PoseStamped`` and ``std_msgs/msg/Float64`` reading in, its body-frame
``geometry_msgs/msg/Twist`` out, reliable, keep last 10), the same safety rules and the
same run folder:

- data older than ``timeout_s`` (by when it arrived, on a monotonic clock) is not fresh:
  the robot is left out of the others' neighbours and gets a zero command;
- every command is held to ``max_speed_mps`` (default ``swarm.speed_mps``);
- at the end of the run, on Ctrl-C or SIGTERM, and on any error, every robot gets a
  zero ``Twist`` (three times over: a lost message must not leave a robot moving);
- non-finite or absurd poses and readings, replays (a stamp not newer than the last)
  and floods (more than 20 messages of a kind from one robot in one control period)
  are counted and dropped (rclpy itself drops what does not deserialise);
- the run folder is ``sans drive``'s: ``scenario.toml``, ``samples.csv`` (whose
  ``value`` is the reading the robot reported), ``run.mcap``, ``metrics.json``.

rclpy comes from the lab's ROS 2 (a sourced installation, or the ``ros-jazzy-*``
packages from pip) and is imported only here: it is not a requirement of the wheel.
"""

from __future__ import annotations

import argparse
import datetime
import math
import shutil
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

import sans
from sans.testbed import testbed_topics

#: Messages of one kind from one robot accepted per control period (as ``sans drive``).
FLOOD_PER_STEP = 20
#: Positions beyond this (metres) are absurd for a testbed (as ``sans drive``).
MAX_POSITION_M = 1e6
#: The history depth of every topic.
QOS_DEPTH = 10


def yaw(q: Any) -> float:
    """The heading of a quaternion (rotation about z)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class Counts:
    """What the node dropped, and why."""

    def __init__(self) -> None:
        self.steps = 0
        self.missed_deadlines = 0
        self.stale = 0
        self.rejected = 0
        self.replays = 0
        self.floods = 0
        self.limited = 0

    def line(self, name: str, rate: float, rmw: str, interrupted: bool) -> str:
        return (
            f"{name}: {self.steps} control steps at {rate:g} Hz on ROS 2 ({rmw}) ({self.missed_deadlines} missed "
            f"deadlines); dropped: {self.stale} stale robot-steps, {self.rejected} rejected, {self.replays} "
            f"replayed, {self.floods} flooding; {self.limited} commands held to the speed limit"
            + (" (stopped by a signal)" if interrupted else "")
        )


class Latest:
    """One robot's latest data, by when it arrived."""

    def __init__(self) -> None:
        self.pose: tuple[list[float], float] | None = None
        self.reading: tuple[float, float] | None = None
        self.pose_stamp: tuple[int, int] | None = None
        self.reading_stamp: int | None = None
        self.poses_this_step = 0
        self.readings_this_step = 0


def take_pose(latest: Latest, msg: Any, counts: Counts) -> None:
    """Keeps a pose as the robot's latest, or counts why not."""
    latest.poses_this_step += 1
    if latest.poses_this_step > FLOOD_PER_STEP:
        counts.floods += 1
        return
    p = msg.pose
    pose = [p.position.x, p.position.y, yaw(p.orientation)]
    if not all(math.isfinite(x) for x in pose) or max(abs(pose[0]), abs(pose[1])) > MAX_POSITION_M:
        counts.rejected += 1
        return
    stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
    if latest.pose_stamp is not None and stamp <= latest.pose_stamp:
        counts.replays += 1
        return
    latest.pose_stamp = stamp
    latest.pose = (pose, time.monotonic())


def take_reading(latest: Latest, msg: Any, source_ns: int | None, counts: Counts) -> None:
    """Keeps a reading as the robot's latest, or counts why not (a reading has no stamp
    of its own: the middleware's source timestamp, where it gives one, orders them)."""
    latest.readings_this_step += 1
    if latest.readings_this_step > FLOOD_PER_STEP:
        counts.floods += 1
        return
    x = float(msg.data)
    if not math.isfinite(x) or abs(x) > 1e300:
        counts.rejected += 1
        return
    if source_ns:
        if latest.reading_stamp is not None and source_ns <= latest.reading_stamp:
            counts.replays += 1
            return
        latest.reading_stamp = source_ns
    latest.reading = (x, time.monotonic())


def metrics_table(metrics: dict[str, Any]) -> str:
    """The metrics as ``sans run`` and ``sans drive`` print them."""
    width = max(len(k) for k in metrics)
    rows = [f"{'metric':<{width}}  value", f"{'-' * width}  ------------"]
    for k, v in metrics.items():
        text = "-" if v is None else ("yes" if v is True else "no" if v is False else f"{v:.4f}" if isinstance(v, float) else str(v))
        rows.append(f"{k:<{width}}  {text}")
    return "\n".join(rows)


def prepare(out: str | None, name: str, force: bool) -> Path:
    """The run folder: ``out``, or ``out/<name>-<YYYYmmdd-HHMMSS>/``; an explicit one that
    is not empty is refused unless ``force`` replaces it."""
    if out is None:
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        # The scenario's name as one safe folder name (no `/`, no `..`).
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip(".") or "run"
        base = Path("out") / f"{safe}-{stamp}"
        path, n = base, 1
        while path.exists():
            n += 1
            path = Path(f"{base}-{n}")
        return path
    path = Path(out)
    if path.exists() and any(path.iterdir()):
        if not force:
            raise SystemExit(f"error: {path} exists and is not empty: give --force to replace it")
        shutil.rmtree(path)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sans.ros2", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="the scenario file; its [testbed] table names the robots and their topics")
    parser.add_argument("--duration", type=float, help="how long to drive, seconds (default: the scenario's duration)")
    parser.add_argument("--rate", type=float, help="the control rate, Hz (default: the [testbed] rate)")
    parser.add_argument("--out", help="output folder (default: out/<name>-<YYYYmmdd-HHMMSS>/)")
    parser.add_argument("--force", action="store_true", help="replace --out if it exists and is not empty")
    args = parser.parse_args(argv)

    try:
        scenario = sans.Scenario.load(args.scenario)
    except sans.SansError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    testbed = scenario.to_dict().get("testbed")
    if testbed is None:
        print(
            f"error: {args.scenario}: no [testbed] table: name the robots (`robots = [...]`) and their topics there",
            file=sys.stderr,
        )
        return 2
    for flag, v in (("--duration", args.duration), ("--rate", args.rate)):
        if v is not None and not (math.isfinite(v) and v > 0):
            print(f"error: {flag} must be a number greater than 0, found {v}", file=sys.stderr)
            return 2
    try:
        scenario = scenario.at_control_rate(args.rate, args.duration)
    except sans.SansError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    rate = float(scenario.to_dict()["testbed"]["rate_hz"])
    try:
        # The lab's ROS 2, which ships no type stubs: checked where it is installed.
        import rclpy  # type: ignore[import-not-found, unused-ignore]
        from geometry_msgs.msg import PoseStamped, Twist  # type: ignore[import-not-found, unused-ignore]
        from rclpy.duration import Duration  # type: ignore[import-not-found, unused-ignore]
        from rclpy.executors import SingleThreadedExecutor  # type: ignore[import-not-found, unused-ignore]
        from rclpy.qos import QoSProfile, ReliabilityPolicy  # type: ignore[import-not-found, unused-ignore]
        from rclpy.signals import SignalHandlerOptions  # type: ignore[import-not-found, unused-ignore]
        from std_msgs.msg import Float64  # type: ignore[import-not-found, unused-ignore]
    except ImportError as e:
        print(
            f"error: python -m sans.ros2 needs ROS 2's rclpy, geometry_msgs and std_msgs ({e}): source the lab's "
            "ROS 2 setup, or `pip install ros-jazzy-rclpy ros-jazzy-geometry-msgs ros-jazzy-std-msgs "
            "ros-jazzy-rmw-fastrtps-cpp`",
            file=sys.stderr,
        )
        return 2

    robots = list(testbed["robots"])
    topic = testbed_topics(testbed)
    timeout = float(testbed.get("timeout_s", 0.5))
    limit = float(testbed.get("max_speed_mps") or scenario.to_dict()["swarm"]["speed_mps"])
    out = prepare(args.out, scenario.name, args.force)
    controller = sans.Controller(scenario, out=out)

    # Ctrl-C and SIGTERM set a flag the loop reads at each step (and while it waits), so
    # a signal never lands half-way through a step or through the stop. Our handlers,
    # not rclpy's: rclpy's would shut the context down before the robots were stopped.
    stop = threading.Event()
    signals = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, frame: stop.set()) for s in signals}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("sans_swarm")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    counts = Counts()
    latest = [Latest() for _ in robots]
    # The callbacks run on the executor's thread, as soon as a message arrives (so its
    # arrival time is when it came, whatever the loop is doing); the loop reads under
    # the same lock.
    lock = threading.Lock()
    twists = [node.create_publisher(Twist, topic["command"].replace("{robot}", r), qos) for r in robots]

    def on_pose(i: int) -> Any:
        def callback(msg: Any) -> None:
            with lock:
                take_pose(latest[i], msg, counts)

        return callback

    def on_reading(i: int) -> Any:
        # Two parameters: rclpy then hands over the message's info, with the writer's
        # source timestamp that orders readings.
        def callback(msg: Any, info: Any) -> None:
            source = info.get("source_timestamp") if isinstance(info, dict) else getattr(info, "source_timestamp", None)
            with lock:
                take_reading(latest[i], msg, source, counts)

        return callback

    for i, r in enumerate(robots):
        node.create_subscription(PoseStamped, topic["pose"].replace("{robot}", r), on_pose(i), qos)
        node.create_subscription(Float64, topic["reading"].replace("{robot}", r), on_reading(i), qos)
    spinner = threading.Thread(target=executor.spin, name="sans-ros2-spin", daemon=True)
    spinner.start()

    def send(i: int, vx: float, vy: float, wz: float) -> None:
        t = Twist()
        t.linear.x, t.linear.y, t.angular.z = float(vx), float(vy), float(wz)
        twists[i].publish(t)

    def stop_all() -> None:
        """Three zero commands to every robot, each send on its own (one that fails does
        not keep the others from going), then up to half a second for them to leave."""
        for _ in range(3):
            for i in range(len(robots)):
                try:
                    send(i, 0.0, 0.0, 0.0)
                except Exception as e:  # noqa: BLE001 - the other robots must still be stopped
                    print(f"error: the stop to robot {robots[i]}: {e}", file=sys.stderr)
        until = time.monotonic() + 0.5
        for publisher in twists:
            try:
                publisher.wait_for_all_acked(Duration(seconds=max(0.0, until - time.monotonic())))
            except Exception:  # noqa: BLE001, S110 - a middleware without acknowledgements
                pass

    period = 1.0 / rate
    code = 0
    result = None
    try:
        start = time.monotonic()
        for k in range(scenario.steps + 1):
            deadline = start + k * period
            if stop.wait(max(0.0, deadline - time.monotonic())):
                break
            now = time.monotonic()
            if now > deadline + period:
                counts.missed_deadlines += 1
            poses = np.full((len(robots), 3), np.nan)
            readings = np.full(len(robots), np.nan)
            with lock:
                for i, l in enumerate(latest):
                    if l.pose and l.reading and now - l.pose[1] <= timeout and now - l.reading[1] <= timeout:
                        poses[i], readings[i] = l.pose[0], l.reading[0]
                    else:
                        counts.stale += 1
                    l.poses_this_step = l.readings_this_step = 0
            cmd = controller.command(k * period, poses, readings)
            for i, (vx, vy, wz) in enumerate(cmd.body_velocity):
                speed = math.sqrt(vx * vx + vy * vy)
                if speed > limit:
                    vx, vy = vx * limit / speed, vy * limit / speed
                    counts.limited += 1
                send(i, vx, vy, wz)
            counts.steps += 1
    except Exception as e:  # noqa: BLE001 - the robots are stopped first, then it is reported
        print(f"error: {e}", file=sys.stderr)
        code = 1
    finally:
        # From here on a second signal is ignored: the stop must go out whole.
        for s in signals:
            signal.signal(s, signal.SIG_IGN)
        stop_all()
        try:
            result = controller.close()
        except sans.SansError as e:
            print(f"error: {e}", file=sys.stderr)
            code = code or 3
        rmw = rclpy.get_rmw_implementation_identifier()
        executor.shutdown()
        spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
        for s, h in previous.items():
            signal.signal(s, h)
    interrupted = stop.is_set()
    print(counts.line(scenario.name, rate, rmw, interrupted))
    if result is not None:
        print(metrics_table(result["metrics"]))
        print(f"wrote {out} (not reproducible: a drive run's samples are what the robots did)")
        for f in result["files"]:
            print(f"  {f}")
    return code


if __name__ == "__main__":
    sys.exit(main())
