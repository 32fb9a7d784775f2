# One quasi-static step for the solver: ramp the imposed mean stretch to `stretch`.
# Sent by the rig on /rig/stretch_command; answered by one RigState with the same seq.

std_msgs/Header header   # stamp: when the rig sent the command; frame_id unused
uint64 seq               # command sequence number, echoed by RigState.seq
float64 stretch          # imposed mean stretch lambda = current length / reference length (> 0)
bool has_rate            # false: quasi-static (the rig waits for each answer)
float64 rate             # requested stretch rate d(lambda)/dt [1/s], read only if has_rate
