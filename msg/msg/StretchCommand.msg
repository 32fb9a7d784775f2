# One quasi-static step for the solver: ramp the imposed mean stretch to `stretch` (displacement
# control), or the imposed tension to `tension` (load control), as `control` says.
# Sent by the rig on /rig/stretch_command; answered by one RigState with the same seq and rig_id.
#
# rig_id names the sending rig for this run; `stretch-rig rig` sends
# "<namespace>/<node name>#<16 hex digits, random per run>", any other peer may send any text
# ("" included). The solver keeps one cylinder per rig_id (see RigState.msg).
#
# control says which field the solver reads; the other is not read (`stretch-rig rig` sends NaN
# there). A control value other than the two below is refused with PHASE_ERROR naming them.
# * CONTROL_STRETCH (0, what a peer that leaves the field at its default sends): `stretch` must
#   lie within [1e-100, 1e100] (where the models' closed forms are finite and accurate in
#   float64), and one command may change it by at most the solver's max_jump_ratio (x10 by
#   default); outside, PHASE_ERROR naming the limit.
# * CONTROL_TENSION (1): `tension` [pi mu a^2] must be finite and within what a homogeneous state
#   of the models' stretch range carries: [T(1e-100), T(1e100)] of the cylinder's law (for
#   neo-Hookean about [-1e200, 1e100]; below it the cylinder would be compressed
#   beyond 1e-100), open at a Gent law's locking stretches; outside, PHASE_ERROR naming the
#   range. No jump limit: a snap-through is what load control does. The answer's `stretch` is
#   the mean stretch the cylinder took (RigState carries both). A model without load control
#   refuses it by name.
# Every refusal leaves the rig's cylinder as it was.

uint8 CONTROL_STRETCH = 0
uint8 CONTROL_TENSION = 1

std_msgs/Header header   # stamp: when the rig sent the command; frame_id unused
uint64 seq               # command sequence number, echoed by RigState.seq
string rig_id            # the sending rig's identity, echoed by RigState.rig_id
float64 stretch          # imposed mean stretch lambda = current length / reference length; read if control == CONTROL_STRETCH
bool has_rate            # false: quasi-static (the rig waits for each answer)
float64 rate             # requested rate of the imposed quantity (d(lambda)/dt [1/s] or dT/dt [pi mu a^2/s]), read only if has_rate; the models are quasi-static and do not use it
uint8 control            # CONTROL_* above
float64 tension          # imposed tension [pi mu a^2]; read if control == CONTROL_TENSION
