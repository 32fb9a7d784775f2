# One quasi-static step for the solver: ramp the imposed mean stretch to `stretch`.
# Sent by the rig on /rig/stretch_command; answered by one RigState with the same seq and rig_id.
#
# rig_id names the sending rig for this run; `stretch-rig rig` sends
# "<namespace>/<node name>#<16 hex digits, random per run>", any other peer may send any text
# ("" included). The solver keeps one cylinder per rig_id (see RigState.msg).
# stretch must lie within [1e-100, 1e100] (where the models' closed forms are finite and
# accurate in float64); a stretch outside it is refused with PHASE_ERROR naming the limit.

std_msgs/Header header   # stamp: when the rig sent the command; frame_id unused
uint64 seq               # command sequence number, echoed by RigState.seq
string rig_id            # the sending rig's identity, echoed by RigState.rig_id
float64 stretch          # imposed mean stretch lambda = current length / reference length
bool has_rate            # false: quasi-static (the rig waits for each answer)
float64 rate             # requested stretch rate d(lambda)/dt [1/s], read only if has_rate
