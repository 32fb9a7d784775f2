#!/usr/bin/env python3
"""Smoke-test publisher: std_msgs/Float64 on /rig/tension and stretch_rig_msgs/StretchCommand
on /rig/stretch_command. Waits (bounded) for a subscriber on both topics, publishes
COUNT messages on each, then exits. Run inside tools/lo-netns after sourcing VENV/setup.sh."""
import sys
import time

import rclpy
from std_msgs.msg import Float64
from stretch_rig_msgs.msg import StretchCommand

COUNT = 5
MATCH_TIMEOUT_S = 15.0


def main():
    rclpy.init()
    node = rclpy.create_node('smoke_publisher')
    tension_pub = node.create_publisher(Float64, '/rig/tension', 10)
    command_pub = node.create_publisher(StretchCommand, '/rig/stretch_command', 10)
    deadline = time.monotonic() + MATCH_TIMEOUT_S
    while (tension_pub.get_subscription_count() == 0
           or command_pub.get_subscription_count() == 0):
        if time.monotonic() > deadline:
            print('publisher: no subscriber matched within %.0f s' % MATCH_TIMEOUT_S)
            return 1
        rclpy.spin_once(node, timeout_sec=0.1)
    print('publisher: matched, publishing %d messages per topic' % COUNT, flush=True)
    for seq in range(1, COUNT + 1):
        cmd = StretchCommand()
        cmd.header.stamp = node.get_clock().now().to_msg()
        cmd.header.frame_id = 'rig'
        cmd.seq = seq
        cmd.stretch = 1.0 + 0.1 * seq
        cmd.has_rate = seq % 2 == 0
        cmd.rate = 0.01 * seq
        command_pub.publish(cmd)
        tension_pub.publish(Float64(data=0.5 * seq))
        print('publisher: sent seq=%d stretch=%.2f tension=%.2f'
              % (seq, cmd.stretch, 0.5 * seq), flush=True)
        time.sleep(0.2)
    time.sleep(1.0)  # let reliable delivery finish before the participant goes away
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
