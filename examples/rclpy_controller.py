#!/usr/bin/env python3
"""A ROS 2 node that drives real robots with a SANS scenario's behaviours.

The lab's own loop around `sans.Controller`: poses from motion capture
(`geometry_msgs/msg/PoseStamped` per robot), readings from each robot's sensor
(`std_msgs/msg/Float64`), a body-frame `geometry_msgs/msg/Twist` per robot out, at the
scenario's control rate (1 / dt_s). Data older than `--timeout` seconds is not fresh:
that robot is left out of the others' neighbours and gets a zero twist; every robot
gets a zero twist when the node stops.

Documented, not run by SANS's tests (it needs a ROS 2 installation with rclpy):

    python3 examples/rclpy_controller.py scenarios/goto.toml --robots r0 r1 r2

Topics, for robot `r0`: `/r0/pose` and `/r0/reading` in, `/r0/cmd_vel` out.
"""

import argparse
import math
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.node import Node
from std_msgs.msg import Float64

import sans


def yaw(q) -> float:
    """The heading of a quaternion (rotation about z)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class SwarmNode(Node):
    def __init__(self, scenario: sans.Scenario, robots: list[str], timeout: float):
        super().__init__("sans_swarm")
        self.controller = sans.Controller(scenario)
        self.robots = robots
        self.timeout = timeout
        n = len(robots)
        self.poses = np.full((n, 3), np.nan)
        self.readings = np.full(n, np.nan)
        self.pose_at = np.full(n, -math.inf)
        self.reading_at = np.full(n, -math.inf)
        self.start = time.monotonic()
        self.twists = [self.create_publisher(Twist, f"/{r}/cmd_vel", 10) for r in robots]
        for i, r in enumerate(robots):
            self.create_subscription(PoseStamped, f"/{r}/pose", lambda m, i=i: self.on_pose(i, m), 10)
            self.create_subscription(Float64, f"/{r}/reading", lambda m, i=i: self.on_reading(i, m), 10)
        self.create_timer(scenario.dt_s, self.tick)

    def on_pose(self, i: int, m: PoseStamped) -> None:
        p = m.pose
        self.poses[i] = [p.position.x, p.position.y, yaw(p.orientation)]
        self.pose_at[i] = time.monotonic()

    def on_reading(self, i: int, m: Float64) -> None:
        self.readings[i] = m.data
        self.reading_at[i] = time.monotonic()

    def tick(self) -> None:
        now = time.monotonic()
        poses, readings = self.poses.copy(), self.readings.copy()
        stale = (now - self.pose_at > self.timeout) | (now - self.reading_at > self.timeout)
        poses[stale] = np.nan
        readings[stale] = np.nan
        cmd = self.controller.command(now - self.start, poses, readings)
        for publisher, (vx, vy, wz) in zip(self.twists, cmd.body_velocity):
            t = Twist()
            t.linear.x, t.linear.y, t.angular.z = float(vx), float(vy), float(wz)
            publisher.publish(t)

    def stop_all(self) -> None:
        for publisher in self.twists:
            publisher.publish(Twist())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--robots", nargs="+", required=True, help="one name per robot, in robot order")
    parser.add_argument("--timeout", type=float, default=0.5, help="seconds before data is stale")
    args = parser.parse_args()
    scenario = sans.Scenario.load(args.scenario)
    if len(args.robots) != scenario.count:
        raise SystemExit(f"{args.scenario} has {scenario.count} robots; name each with --robots")
    rclpy.init()
    node = SwarmNode(scenario, args.robots, args.timeout)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.stop_all()
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
