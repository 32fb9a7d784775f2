# The solver's answer to one StretchCommand (or an error report for a rejected one).
# Published on /rig/state. Lengths in the reference radius a, forces in pi mu a^2.

uint8 PHASE_HOMOGENEOUS = 0
uint8 PHASE_SEPARATED = 1
uint8 PHASE_ERROR = 255

std_msgs/Header header   # stamp: when the answer was computed
uint64 seq               # seq of the StretchCommand this answers
float64 stretch          # imposed mean stretch
float64 gamma            # elastocapillary number Gamma = gamma / (mu a)
float64 tension          # axial force [pi mu a^2]
float64 amplitude        # bead radius minus string radius [a] (0 when homogeneous)
float64 bead_fraction    # reference-length fraction of the bead phase
uint8 phase              # PHASE_* above
string model             # fidelity that answered: theory, wall1d or fem
float64 solve_time       # wall-clock time of the step [s]
uint32 newton_iterations # Newton iterations of the step (0 for the closed-form theory)
float64 residual         # final residual norm of the step, in the model's units
float64 error_vs_theory  # relative tension difference from the infinite-cylinder theory
string error             # why the command was rejected; empty unless phase == PHASE_ERROR
