#!/usr/bin/env python3
"""Smoke-test subscriber: waits (bounded) for COUNT std_msgs/Float64 on /rig/tension and
COUNT stretch_rig_msgs/StretchCommand on /rig/stretch_command. Exit 0 when both arrived, 1 on
time-out. Run inside tools/lo-netns after sourcing VENV/setup.sh."""
import sys
import time

import rclpy
from std_msgs.msg import Float64
from stretch_rig_msgs.msg import StretchCommand

COUNT = 5
TIMEOUT_S = 30.0


def main():
    rclpy.init()
    node = rclpy.create_node('smoke_subscriber')
    got = {'tension': [], 'command': []}

    def on_tension(msg):
        got['tension'].append(msg.data)
        print('subscriber: /rig/tension data=%.2f' % msg.data, flush=True)

    def on_command(msg):
        got['command'].append(msg.seq)
        print('subscriber: /rig/stretch_command %r' % (msg,), flush=True)

    node.create_subscription(Float64, '/rig/tension', on_tension, 10)
    node.create_subscription(StretchCommand, '/rig/stretch_command', on_command, 10)
    print('subscriber: waiting', flush=True)
    deadline = time.monotonic() + TIMEOUT_S
    while len(got['tension']) < COUNT or len(got['command']) < COUNT:
        if time.monotonic() > deadline:
            break
        rclpy.spin_once(node, timeout_sec=0.1)
    types = dict(node.get_topic_names_and_types())
    print('subscriber: graph types: /rig/tension=%s /rig/stretch_command=%s'
          % (types.get('/rig/tension'), types.get('/rig/stretch_command')))
    ok = len(got['tension']) >= COUNT and len(got['command']) >= COUNT
    print('subscriber: %s: %d tension, %d stretch_command (seq %s)'
          % ('PASS' if ok else 'FAIL', len(got['tension']), len(got['command']),
             got['command']))
    node.destroy_node()
    rclpy.shutdown()
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
