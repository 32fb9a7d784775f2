# The solver's answer to one StretchCommand (or an error report for a rejected one).
# Published on /rig/state. Lengths in the reference radius a, forces in pi mu a^2.
#
# Sessions: the solver keeps one cylinder per rig_id, so two rigs on one solver never share a
# state, and a rig accepts only the states that echo its own rig_id and a seq it is waiting for.
# At most 8 cylinders are kept; a ninth rig_id takes the place of the one idle longest, whose
# later commands are refused (PHASE_ERROR naming the expired session), never answered from a
# fresh cylinder.
#
# Whenever phase != PHASE_ERROR every float64 is finite: the solver turns an answer holding a
# non-finite value into a PHASE_ERROR naming the field. A refused command leaves the cylinder
# as it was.
#
# bead_fraction: in a separated state, the reference-length fraction of the bead phase; in a
# homogeneous state 1 for a bead state and 0 for a string state, in every model (bead side:
# stretch below the inflection of the homogeneous tension, (8/Gamma)^(2/3), which lies between
# the spinodals).
#
# tension_error_estimate: estimated absolute discretisation error of `tension` [pi mu a^2]
# against the exact solution of the same model's continuum problem; 0 for the closed-form
# theory; -1 when the model gives no estimate. amplitude_error_estimate: the same for
# `amplitude` [a].

uint8 PHASE_HOMOGENEOUS = 0
uint8 PHASE_SEPARATED = 1
uint8 PHASE_ERROR = 255

std_msgs/Header header   # stamp: when the answer was computed
uint64 seq               # seq of the StretchCommand this answers
string rig_id            # rig_id of the StretchCommand this answers
float64 stretch          # mean stretch: the imposed one, or under CONTROL_TENSION the one the cylinder took
float64 gamma            # elastocapillary number Gamma = gamma / (mu a)
float64 tension          # axial force [pi mu a^2]: the imposed one under CONTROL_TENSION (see StretchCommand.msg)
float64 amplitude        # bead radius minus string radius [a] (0 when homogeneous)
float64 bead_fraction    # reference-length fraction of the bead phase (see above)
uint8 phase              # PHASE_* above
string model             # fidelity that answered: theory, wall1d or fem; then the law unless neo-Hookean ("fem gent jm=20")
float64 solve_time       # wall-clock time of the step [s], failed steps included
uint32 newton_iterations # Newton iterations of the step (0 for the closed-form theory)
float64 residual         # final residual norm of the step, in the model's units
float64 error_vs_theory  # relative tension difference from the infinite-cylinder theory (under CONTROL_TENSION: relative stretch difference)
float64 tension_error_estimate    # [pi mu a^2], see above; -1: no estimate
float64 amplitude_error_estimate  # [a], see above; -1: no estimate
string error             # why the command was rejected; empty unless phase == PHASE_ERROR
