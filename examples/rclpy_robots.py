#!/usr/bin/env python3
"""A scenario's ``[testbed]`` robots as real ROS 2 nodes: the lab that ``python -m
sans.ros2`` drives, written with rclpy (Jazzy's Python client on the lab's middleware).

    python examples/rclpy_robots.py scenarios/testbed_min.toml --duration 30 &
    python -m sans.ros2 scenarios/testbed_min.toml

Each robot is its own node (``robot_<name>``): it publishes its
``geometry_msgs/msg/PoseStamped`` (as motion capture would) and its ``std_msgs/msg/Float64``
reading on the scenario's topics, and moves by the body-frame ``geometry_msgs/msg/Twist``
it receives through a first-order lag, with noise on poses and readings, messages lost
at random, a watchdog that stops it without fresh commands and ``--silent`` for a dead
robot: the motion of ``python -m sans.testbed`` (its ``Fleet``), on ROS 2 itself. It logs
every command (``--log``, JSON lines), prints ``ready`` once its robots are up and a
JSON summary on exit.
``tests/ros2/test_ros2.py`` runs it against the node over Fast DDS on loopback.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64

from sans.testbed import Fleet, robot_arguments


class Stop(Exception):
    """SIGINT or SIGTERM."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    robot_arguments(parser)
    args = parser.parse_args(argv)
    fleet = Fleet(args)

    def stop(signum: int, frame: object) -> None:
        raise Stop

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, stop)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor()
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    stats = {"published": 0, "dropped": 0}
    nodes, publishers = [], []
    for i, robot in enumerate(fleet.robots):
        node = rclpy.create_node(f"robot_{robot.name}")
        executor.add_node(node)
        nodes.append(node)
        publishers.append(
            (node.create_publisher(PoseStamped, fleet.topic("pose", i), qos),
             node.create_publisher(Float64, fleet.topic("reading", i), qos))
        )

        def on_command(msg: Twist, i: int = i) -> None:
            fleet.command(i, (msg.linear.x, msg.linear.y, msg.angular.z))

        node.create_subscription(Twist, fleet.topic("command", i), on_command, qos)

    def publish(publisher: object, msg: object) -> None:
        if fleet.dropped():
            fleet.count(stats, "dropped")
            return
        publisher.publish(msg)  # type: ignore[attr-defined]
        fleet.count(stats, "published")

    def publish_robot(i: int, x: float, y: float, heading: float, value: float, stamp: int) -> None:
        poses, readings = publishers[i]
        pose = PoseStamped()
        pose.header.stamp.sec, pose.header.stamp.nanosec = stamp // 10**9, stamp % 10**9
        pose.header.frame_id = "world"
        pose.pose.position.x, pose.pose.position.y = x, y
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(heading / 2.0), math.cos(heading / 2.0)
        publish(poses, pose)
        publish(readings, Float64(data=value))

    def spin_for(seconds: float) -> None:
        until = time.monotonic() + seconds
        while (left := until - time.monotonic()) > 0:
            executor.spin_once(timeout_sec=left)

    # The robots are up: a supervisor (or a test) may start the swarm's node now.
    print("ready", flush=True)
    try:
        fleet.run(publish_robot, spin_for)
    except (Stop, KeyboardInterrupt):
        pass
    finally:
        with fleet.lock:
            counted = dict(stats)
        print(fleet.summary(**counted), flush=True)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
