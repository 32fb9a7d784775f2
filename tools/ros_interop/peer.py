#!/usr/bin/env python3
"""The real-ROS 2 side of tests/ros_interop.rs (rclpy, rmw_fastrtps_cpp).

  peer.py drive NAMESPACE STRETCH...   drive the Rust solver: one StretchCommand per stretch on
                                       NAMESPACE/stretch_command, each after the RigState of the
                                       previous one; print one JSON line per answer with the state
                                       and the std_msgs/Float64 received on NAMESPACE/tension.
  peer.py serialize                    print one JSON object: message type -> hex of
                                       rclpy.serialization.serialize_message (an independent CDR
                                       encoder) for fixed sample messages. Opens no participant.

Run inside a loopback-only network namespace after sourcing VENV/setup.sh."""
import json
import math
import sys
import time

MATCH_TIMEOUT_S = 20.0
ANSWER_TIMEOUT_S = 10.0
SETTLE_S = 1.0


def samples():
    """The sample messages; tests/ros_interop.rs builds the same values in Rust."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Float64, Header
    from stretch_rig.msg import CylinderProfile, RigState, StretchCommand
    header = Header(stamp=Time(sec=1700000000, nanosec=123456789), frame_id='rig_frame')
    command = StretchCommand(header=header, seq=42, rig_id='/rig/rig#00ff00ff00ff00ff',
                             stretch=1.75, has_rate=True, rate=-0.125)
    state = RigState(header=Header(stamp=Time(sec=-5, nanosec=7), frame_id=''), seq=2**40 + 3,
                     rig_id='odd', stretch=2.5, gamma=10.0, tension=9.25,
                     amplitude=1.2111097100082966, bead_fraction=0.25,
                     phase=RigState.PHASE_SEPARATED, model='theory', solve_time=1.5e-7,
                     newton_iterations=17, residual=3e-14, error_vs_theory=-0.0,
                     tension_error_estimate=2.5e-5, amplitude_error_estimate=-1.0,
                     error='odd len')
    profile = CylinderProfile(header=header, seq=9, z=[0.0, 0.5, 1.0], radius=[1.0, 0.9, 0.8],
                              stretch=[1.0, 1.5, 2.0], pressure=[])
    return {'Float64': Float64(data=-2.5), 'StretchCommand': command, 'RigState': state,
            'CylinderProfile': profile}


def serialize():
    from rclpy.serialization import serialize_message
    print(json.dumps({name: serialize_message(msg).hex() for name, msg in samples().items()}))
    return 0


def drive(namespace, stretches):
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64
    from stretch_rig.msg import RigState, StretchCommand

    def reliable(depth):
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                          reliability=ReliabilityPolicy.RELIABLE)

    rclpy.init()
    node = rclpy.create_node('interop_peer', namespace=namespace)
    states, tensions = {}, []
    node.create_subscription(RigState, 'state', lambda m: states.setdefault(m.seq, m), reliable(1000))
    node.create_subscription(Float64, 'tension', lambda m: tensions.append(m.data), reliable(100))
    commands = node.create_publisher(StretchCommand, 'stretch_command', reliable(1000))
    deadline = time.monotonic() + MATCH_TIMEOUT_S
    while (commands.get_subscription_count() == 0
           or node.count_publishers(namespace + '/state') == 0
           or node.count_publishers(namespace + '/tension') == 0):
        if time.monotonic() > deadline:
            print('peer: the Rust solver was not discovered within %.0f s' % MATCH_TIMEOUT_S,
                  file=sys.stderr)
            return 1
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + SETTLE_S
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    for seq, stretch in enumerate(stretches, start=1):
        command = StretchCommand(seq=seq, rig_id='interop_peer', stretch=stretch)
        command.header.stamp = node.get_clock().now().to_msg()
        seen = len(tensions)
        commands.publish(command)
        deadline = time.monotonic() + ANSWER_TIMEOUT_S
        while seq not in states:
            if time.monotonic() > deadline:
                print('peer: no RigState for seq %d within %.0f s' % (seq, ANSWER_TIMEOUT_S),
                      file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        state = states[seq]
        # The solver publishes the state first, then /tension for an accepted command.
        deadline = time.monotonic() + ANSWER_TIMEOUT_S
        while state.phase != RigState.PHASE_ERROR and len(tensions) == seen:
            if time.monotonic() > deadline:
                print('peer: no /tension for seq %d' % seq, file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        tension = tensions[-1] if len(tensions) > seen else None

        def num(x):
            return None if math.isnan(x) else x
        print(json.dumps({'seq': state.seq, 'stretch': num(state.stretch), 'phase': state.phase,
                          'tension': num(state.tension), 'tension_topic': tension,
                          'model': state.model, 'rig_id': state.rig_id,
                          'error': state.error}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def main(argv):
    if argv[:1] == ['serialize']:
        return serialize()
    if argv[:1] == ['drive'] and len(argv) >= 3:
        return drive(argv[1], [float(s) for s in argv[2:]])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
