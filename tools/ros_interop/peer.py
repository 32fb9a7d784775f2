#!/usr/bin/env python3
"""The real-ROS 2 side of tests/ros_interop.rs (rclpy, rmw_fastrtps_cpp).

  peer.py drive NAMESPACE STRETCH...   drive the Rust solver: one StretchCommand per stretch on
                                       NAMESPACE/stretch_command, each after the RigState of the
                                       previous one; print one JSON line per answer with the state
                                       and the std_msgs/Float64 received on NAMESPACE/tension.
  peer.py params NAMESPACE NODE        drive the Rust solver's parameters with rclpy's parameter
                                       client (list, get, describe, set: one taken, two refused),
                                       then a command whose jump only the new limit refuses, and
                                       read /rosout; print one JSON object of what was seen.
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


def reliable(depth):
    """The QoS of the rig topics: reliable, volatile, KeepLast(depth)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE)


def wait_for_solver(node, commands, topics):
    """Spins until the solver reads `commands` and publishes on every topic in `topics`, then for
    the settle time (RustDDS's late-joiner delay); False if it is not discovered in time."""
    import rclpy
    deadline = time.monotonic() + MATCH_TIMEOUT_S
    while commands.get_subscription_count() == 0 or any(node.count_publishers(t) == 0 for t in topics):
        if time.monotonic() > deadline:
            print('peer: the Rust solver was not discovered within %.0f s' % MATCH_TIMEOUT_S,
                  file=sys.stderr)
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + SETTLE_S
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    return True


def drive(namespace, stretches):
    import rclpy
    from std_msgs.msg import Float64
    from stretch_rig.msg import RigState, StretchCommand

    rclpy.init()
    node = rclpy.create_node('interop_peer', namespace=namespace)
    states, tensions = {}, []
    node.create_subscription(RigState, 'state', lambda m: states.setdefault(m.seq, m), reliable(1000))
    node.create_subscription(Float64, 'tension', lambda m: tensions.append(m.data), reliable(100))
    commands = node.create_publisher(StretchCommand, 'stretch_command', reliable(1000))
    if not wait_for_solver(node, commands, [namespace + '/state', namespace + '/tension']):
        return 1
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


def params(namespace, node_name):
    import rclpy
    from rcl_interfaces.msg import Log
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from stretch_rig.msg import RigState, StretchCommand

    rclpy.init()
    node = rclpy.create_node('param_peer', namespace=namespace)
    states, logs = {}, []
    node.create_subscription(RigState, 'state', lambda m: states.setdefault(m.seq, m), reliable(1000))
    node.create_subscription(Log, '/rosout', lambda m: logs.append(m), reliable(1000))
    commands = node.create_publisher(StretchCommand, 'stretch_command', reliable(1000))
    target = namespace.rstrip('/') + '/' + node_name
    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(timeout_sec=MATCH_TIMEOUT_S):
        print('peer: no parameter services of %s within %.0f s' % (target, MATCH_TIMEOUT_S),
              file=sys.stderr)
        return 1

    def call(future):
        rclpy.spin_until_future_complete(node, future, timeout_sec=ANSWER_TIMEOUT_S)
        if not future.done():
            raise RuntimeError('a parameter service did not answer')
        return future.result()

    def value(v):
        return {1: v.bool_value, 2: v.integer_value, 3: v.double_value, 4: v.string_value}.get(v.type)

    out = {}
    out['names'] = sorted(call(client.list_parameters()).result.names)
    wanted = ['gamma', 'model', 'max_jump_ratio', 'publish_profile']
    started = time.monotonic()
    got = call(client.get_parameters(wanted))
    out['get_round_trip_ms'] = (time.monotonic() - started) * 1e3
    out['values'] = {n: value(v) for n, v in zip(wanted, got.values)}
    described = call(client.describe_parameters(['gamma'])).descriptors
    out['gamma_type'] = described[0].type if described else None
    sets = [Parameter('max_jump_ratio', Parameter.Type.DOUBLE, 4.0),
            Parameter('gamma', Parameter.Type.DOUBLE, 12.0),
            Parameter('max_jump_ratio', Parameter.Type.DOUBLE, 0.5)]
    out['sets'] = []
    for p in sets:
        started = time.monotonic()
        r = call(client.set_parameters([p])).results[0]
        out['sets'].append({'name': p.name, 'value': p.value, 'successful': r.successful,
                            'reason': r.reason, 'ms': (time.monotonic() - started) * 1e3})
    out['after'] = {n: value(v) for n, v in
                    zip(['gamma', 'max_jump_ratio'],
                        call(client.get_parameters(['gamma', 'max_jump_ratio'])).values)}
    # From rest (0.214 at Gamma = 10) to 0.5, then a jump of x4.5: inside the start's limit
    # (x8), beyond the new one (x4).
    if not wait_for_solver(node, commands, [namespace + '/state']):
        return 1
    out['answers'] = []
    for seq, stretch in [(1, 0.5), (2, 2.25)]:
        commands.publish(StretchCommand(seq=seq, rig_id='param_peer', stretch=stretch))
        deadline = time.monotonic() + ANSWER_TIMEOUT_S
        while seq not in states:
            if time.monotonic() > deadline:
                print('peer: no RigState for seq %d' % seq, file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        out['answers'].append({'seq': seq, 'phase': states[seq].phase, 'error': states[seq].error})
    deadline = time.monotonic() + ANSWER_TIMEOUT_S
    while not any('rejected command seq 2' in m.msg for m in logs) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    out['rosout'] = [{'name': m.name, 'level': m.level, 'msg': m.msg} for m in logs
                     if m.name.endswith(node_name)]
    print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def main(argv):
    if argv[:1] == ['params'] and len(argv) == 3:
        return params(argv[1], argv[2])
    if argv[:1] == ['serialize']:
        return serialize()
    if argv[:1] == ['drive'] and len(argv) >= 3:
        return drive(argv[1], [float(s) for s in argv[2:]])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
