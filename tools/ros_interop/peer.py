#!/usr/bin/env python3
"""The real-ROS 2 side of tests/ros_interop.rs (rclpy, rmw_fastrtps_cpp).

  peer.py drive NAMESPACE COMMAND...   drive the Rust solver: one StretchCommand per COMMAND on
                                       NAMESPACE/stretch_command, each after the RigState of the
                                       previous one; print one JSON line per answer with the state
                                       and the std_msgs/Float64 received on NAMESPACE/tension.
                                       COMMAND: a stretch (CONTROL_STRETCH, the default control),
                                       tension=T (CONTROL_TENSION, stretch left at 0.0) or
                                       control=N:T (control N, tension T).
  peer.py params NAMESPACE NODE        drive the Rust solver's parameters with rclpy's parameter
                                       client (list, get, describe, set: one taken, two refused),
                                       then a command whose jump only the new limit refuses, and
                                       read /rosout; print one JSON object of what was seen.
  peer.py late NAMESPACE               subscribe to NAMESPACE/state and /profile only now (after the
                                       solver answered), volatile and transient-local; print one
                                       JSON object of the latest samples each got.
  peer.py reset NAMESPACE NODE         drive the solver to 1.0 and 2.0 as rig 'reset_peer', call
                                       NAMESPACE/NODE/reset, then command 2.5 (a jump of x11.7 from
                                       rest: refused) and 1.0; print one JSON object.
  peer.py action NAMESPACE NODE        an ActionClient of NAMESPACE/NODE/run_protocol: one goal to
                                       its end (every feedback), a second goal canceled mid-way, a
                                       third sent while the second runs (rejected), a bad one
                                       (rejected), and /rosout; print one JSON object.
  peer.py abort NAMESPACE NODE         a long goal to NAMESPACE/NODE/run_protocol; print "ready" after
                                       50 feedbacks (the test then stops the rig), then one JSON
                                       object with the result.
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
    from stretch_rig_msgs.msg import CylinderProfile, RigState, StretchCommand
    header = Header(stamp=Time(sec=1700000000, nanosec=123456789), frame_id='rig_frame')
    command = StretchCommand(header=header, seq=42, rig_id='/rig/rig#00ff00ff00ff00ff',
                             stretch=1.75, has_rate=True, rate=-0.125,
                             control=StretchCommand.CONTROL_TENSION, tension=10.5)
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


def num(x):
    """A float for JSON: NaN (a rejected command's measurements) as null."""
    return None if math.isnan(x) else x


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
    from stretch_rig_msgs.msg import RigState, StretchCommand

    rclpy.init()
    node = rclpy.create_node('interop_peer', namespace=namespace)
    states, tensions = {}, []
    node.create_subscription(RigState, 'state', lambda m: states.setdefault(m.seq, m), reliable(1000))
    node.create_subscription(Float64, 'tension', lambda m: tensions.append(m.data), reliable(100))
    commands = node.create_publisher(StretchCommand, 'stretch_command', reliable(1000))
    if not wait_for_solver(node, commands, [namespace + '/state', namespace + '/tension']):
        return 1
    for seq, text in enumerate(stretches, start=1):
        if text.startswith('tension='):
            command = StretchCommand(seq=seq, rig_id='interop_peer',
                                     control=StretchCommand.CONTROL_TENSION,
                                     tension=float(text[len('tension='):]))
        elif text.startswith('control='):
            control, tension = text[len('control='):].split(':')
            command = StretchCommand(seq=seq, rig_id='interop_peer', control=int(control),
                                     tension=float(tension))
        else:
            command = StretchCommand(seq=seq, rig_id='interop_peer', stretch=float(text))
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
        print(json.dumps({'seq': state.seq, 'stretch': num(state.stretch), 'phase': state.phase,
                          'tension': num(state.tension), 'tension_topic': tension,
                          'model': state.model, 'rig_id': state.rig_id,
                          'error': state.error}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def params(namespace, node_name):
    import rclpy
    from rcl_interfaces.msg import Log, ParameterEvent
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from stretch_rig_msgs.msg import RigState, StretchCommand

    rclpy.init()
    node = rclpy.create_node('param_peer', namespace=namespace)
    states, logs = {}, []
    node.create_subscription(RigState, 'state', lambda m: states.setdefault(m.seq, m), reliable(1000))
    node.create_subscription(Log, '/rosout', lambda m: logs.append(m), reliable(1000))
    target = namespace.rstrip('/') + '/' + node_name
    events = []
    node.create_subscription(ParameterEvent, '/parameter_events',
                             lambda m: events.append(m) if m.node == target else None,
                             reliable(1000))
    commands = node.create_publisher(StretchCommand, 'stretch_command', reliable(1000))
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
    described = call(client.describe_parameters(
        ['gamma', 'max_jump_ratio', 'publish_profile'])).descriptors
    out['gamma_type'] = described[0].type if described else None
    out['descriptors'] = {
        d.name: {'type': d.type, 'description': d.description,
                 'additional_constraints': d.additional_constraints, 'read_only': d.read_only,
                 'floating_point_range': [[r.from_value, r.to_value, r.step]
                                          for r in d.floating_point_range],
                 'integer_range': [[r.from_value, r.to_value, r.step] for r in d.integer_range]}
        for d in described}
    sets = [Parameter('max_jump_ratio', Parameter.Type.DOUBLE, 4.0),
            Parameter('gamma', Parameter.Type.DOUBLE, 12.0),
            Parameter('max_jump_ratio', Parameter.Type.DOUBLE, 0.5)]
    out['sets'] = []
    for p in sets:
        started = time.monotonic()
        r = call(client.set_parameters([p])).results[0]
        out['sets'].append({'name': p.name, 'value': p.value, 'successful': r.successful,
                            'reason': r.reason, 'ms': (time.monotonic() - started) * 1e3})
    # All or nothing: a taken ratio with a refused gamma takes neither.
    atomic = call(client.set_parameters_atomically(
        [Parameter('max_jump_ratio', Parameter.Type.DOUBLE, 6.0),
         Parameter('gamma', Parameter.Type.DOUBLE, 12.0)])).result
    out['atomic'] = {'successful': atomic.successful, 'reason': atomic.reason}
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
    deadline = time.monotonic() + ANSWER_TIMEOUT_S
    while not events and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    out['parameter_events'] = [{p.name: value(p.value) for p in e.changed_parameters}
                               for e in events]
    print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def latched(depth=1):
    """transient-local, reliable, KeepLast(depth): a late joiner's QoS."""
    from rclpy.qos import DurabilityPolicy
    qos = reliable(depth)
    qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def spin_until(node, done, timeout):
    import rclpy
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    return True


def late(namespace):
    """Late subscribers: the solver has answered before this node exists."""
    import rclpy
    from stretch_rig_msgs.msg import CylinderProfile, RigState

    rclpy.init()
    node = rclpy.create_node('late_peer', namespace=namespace)
    got = {'volatile_state': [], 'latched_state': [], 'latched_profile': []}
    node.create_subscription(RigState, 'state', lambda m: got['volatile_state'].append(m), reliable(10))
    node.create_subscription(RigState, 'state', lambda m: got['latched_state'].append(m), latched())
    node.create_subscription(CylinderProfile, 'profile', lambda m: got['latched_profile'].append(m),
                             latched())
    started = time.monotonic()
    ok = spin_until(node, lambda: got['latched_state'] and got['latched_profile'], MATCH_TIMEOUT_S)
    waited = time.monotonic() - started
    # A little longer: whatever else the writers' histories hold arrives too.
    end = time.monotonic() + SETTLE_S
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({
        'ok': bool(ok), 'waited_s': waited,
        'volatile_state': [m.seq for m in got['volatile_state']],
        'latched_state': [{'seq': m.seq, 'rig_id': m.rig_id, 'stretch': m.stretch}
                          for m in got['latched_state']],
        'latched_profile': [{'seq': m.seq, 'points': len(m.z)} for m in got['latched_profile']],
    }), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def reset(namespace, node_name):
    import rclpy
    from stretch_rig_msgs.msg import RigState, StretchCommand
    from stretch_rig_msgs.srv import Reset

    rclpy.init()
    node = rclpy.create_node('reset_peer', namespace=namespace)
    states = {}
    node.create_subscription(RigState, 'state', lambda m: states.setdefault(m.seq, m), reliable(1000))
    commands = node.create_publisher(StretchCommand, 'stretch_command', reliable(1000))
    client = node.create_client(Reset, namespace.rstrip('/') + '/' + node_name + '/reset')
    if not client.wait_for_service(timeout_sec=MATCH_TIMEOUT_S):
        print('peer: no reset service within %.0f s' % MATCH_TIMEOUT_S, file=sys.stderr)
        return 1
    if not wait_for_solver(node, commands, [namespace + '/state']):
        return 1

    def command(seq, stretch):
        commands.publish(StretchCommand(seq=seq, rig_id='reset_peer', stretch=stretch))
        if not spin_until(node, lambda: seq in states, ANSWER_TIMEOUT_S):
            raise RuntimeError('no RigState for seq %d' % seq)
        s = states[seq]
        return {'seq': s.seq, 'stretch': s.stretch, 'phase': s.phase, 'tension': num(s.tension),
                'error': s.error}

    def state_of(s):
        return {'seq': s.seq, 'rig_id': s.rig_id, 'stretch': num(s.stretch), 'phase': s.phase,
                'tension': num(s.tension), 'error': s.error}

    out = {'before': [command(1, 1.0), command(2, 2.0)]}
    started = time.monotonic()
    future = client.call_async(Reset.Request(rig_id='reset_peer'))
    rclpy.spin_until_future_complete(node, future, timeout_sec=ANSWER_TIMEOUT_S)
    if not future.done():
        print('peer: the reset service did not answer', file=sys.stderr)
        return 1
    out['reset_ms'] = (time.monotonic() - started) * 1e3
    out['reset'] = state_of(future.result().state)
    out['after'] = [command(3, 2.5), command(4, 1.0)]
    print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def action(namespace, node_name):
    import rclpy
    from action_msgs.msg import GoalStatus
    from rcl_interfaces.msg import Log
    from rclpy.action import ActionClient
    from stretch_rig_msgs.action import RunProtocol

    rclpy.init()
    node = rclpy.create_node('action_peer', namespace=namespace)
    logs = []
    node.create_subscription(Log, '/rosout', lambda m: logs.append(m), reliable(1000))
    name = namespace.rstrip('/') + '/' + node_name + '/run_protocol'
    # A deep feedback history: every feedback at the theory model's rate.
    client = ActionClient(node, RunProtocol, name, feedback_sub_qos_profile=reliable(1000))
    if not client.wait_for_server(timeout_sec=MATCH_TIMEOUT_S):
        print('peer: no action server %s within %.0f s' % (name, MATCH_TIMEOUT_S), file=sys.stderr)
        return 1
    # The feedback and status topics match after the services: wait for them too.
    spin_until(node, lambda: False, SETTLE_S)

    def send(protocol, feedbacks, **waits):
        goal = RunProtocol.Goal(protocol=protocol, **waits)
        sent = time.monotonic()
        future = client.send_goal_async(
            goal, feedback_callback=lambda f: feedbacks.append((time.monotonic(), f.feedback)))
        if not spin_until(node, future.done, ANSWER_TIMEOUT_S):
            raise RuntimeError('no goal response for %r' % protocol)
        return sent, future.result()

    def result_of(handle, timeout):
        future = handle.get_result_async()
        if not spin_until(node, future.done, timeout):
            raise RuntimeError('no result')
        r = future.result()
        res = r.result
        return {'status': r.status, 'commands': res.commands, 'total': res.total,
                'rejected': res.rejected, 'plateau_commands': res.plateau_commands,
                'plateau_tension_error': res.plateau_tension_error, 'solve_time': res.solve_time,
                'wall_time': res.wall_time, 'recorded_in': res.recorded_in, 'stopped': res.stopped}

    out = {'status_codes': {'succeeded': GoalStatus.STATUS_SUCCEEDED,
                            'canceled': GoalStatus.STATUS_CANCELED}}
    # 1. A full cycle: every feedback, then the result.
    first = []
    sent, handle = send('cycle:min:5:0.05', first, settle_s=0.5)
    out['first_accepted'] = handle.accepted
    # rclpy drops the feedback it takes after the goal's result: ask for the result once the
    # last feedback (k = n) is in (the server waits for the request).
    spin_until(node, lambda: first and first[-1][1].command == first[-1][1].commands, 60.0)
    out['first_result'] = result_of(handle, 60.0)
    out['first_feedback'] = [[f.command, f.commands, f.state.seq, f.state.stretch, f.state.phase]
                             for _, f in first]
    if first:
        out['first_feedback_latency_ms'] = (first[0][0] - sent) * 1e3
        span = first[-1][0] - first[0][0]
        out['feedback_rate_hz'] = (len(first) - 1) / span if span > 0 else None
    # 2. A long goal, canceled after its 20th feedback; 3. a goal sent while it runs.
    second = []
    sent2, handle2 = send('cycle:min:5:0.0005', second)
    out['second_accepted'] = handle2.accepted
    spin_until(node, lambda: len(second) >= 20, 30.0)
    if second:
        # The rig's settle is only its first goal's: this is the goal -> first feedback path.
        out['second_feedback_latency_ms'] = (second[0][0] - sent2) * 1e3
    third = []
    _, handle3 = send('steps:1,2', third)
    out['third_accepted'] = handle3.accepted
    out['seen_before_cancel'] = len(second)
    cancel = handle2.cancel_goal_async()
    spin_until(node, cancel.done, ANSWER_TIMEOUT_S)
    out['cancel_goals'] = len(cancel.result().goals_canceling) if cancel.done() else None
    out['second_result'] = result_of(handle2, 30.0)
    out['second_feedbacks'] = len(second)
    # 4. A goal whose protocol does not parse.
    _, handle4 = send('ramp:1:2:0', [])
    out['bad_accepted'] = handle4.accepted
    spin_until(node, lambda: any('ramp STEP' in m.msg for m in logs), ANSWER_TIMEOUT_S)
    out['rosout'] = [{'name': m.name, 'level': m.level, 'msg': m.msg} for m in logs
                     if m.name.endswith(node_name)]
    print(json.dumps(out), flush=True)
    client.destroy()
    node.destroy_node()
    rclpy.shutdown()
    return 0


def abort(namespace, node_name):
    """A goal whose rig is stopped mid-way: the result must still come, ABORTED, saying where."""
    import rclpy
    from rclpy.action import ActionClient
    from stretch_rig_msgs.action import RunProtocol

    rclpy.init()
    node = rclpy.create_node('abort_peer', namespace=namespace)
    client = ActionClient(node, RunProtocol, namespace.rstrip('/') + '/' + node_name + '/run_protocol',
                          feedback_sub_qos_profile=reliable(1000))
    if not client.wait_for_server(timeout_sec=MATCH_TIMEOUT_S):
        print('peer: no action server within %.0f s' % MATCH_TIMEOUT_S, file=sys.stderr)
        return 1
    feedback = []
    future = client.send_goal_async(RunProtocol.Goal(protocol='cycle:min:5:0.0001'),
                                    feedback_callback=lambda f: feedback.append(f.feedback.command))
    if not spin_until(node, future.done, ANSWER_TIMEOUT_S) or not future.result().accepted:
        print('peer: the goal was not accepted', file=sys.stderr)
        return 1
    result = future.result().get_result_async()
    spin_until(node, lambda: len(feedback) >= 50, 30.0)
    print('ready', flush=True)
    if not spin_until(node, result.done, 30.0):
        print('peer: no result after the rig was stopped', file=sys.stderr)
        return 1
    r = result.result()
    print(json.dumps({'status': r.status, 'commands': r.result.commands, 'total': r.result.total,
                      'stopped': r.result.stopped, 'feedbacks': len(feedback)}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def main(argv):
    if argv[:1] == ['params'] and len(argv) == 3:
        return params(argv[1], argv[2])
    if argv[:1] == ['late'] and len(argv) == 2:
        return late(argv[1])
    if argv[:1] == ['reset'] and len(argv) == 3:
        return reset(argv[1], argv[2])
    if argv[:1] == ['action'] and len(argv) == 3:
        return action(argv[1], argv[2])
    if argv[:1] == ['abort'] and len(argv) == 3:
        return abort(argv[1], argv[2])
    if argv[:1] == ['serialize']:
        return serialize()
    if argv[:1] == ['drive'] and len(argv) >= 3:
        return drive(argv[1], argv[2:])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
