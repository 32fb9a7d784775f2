# The deformed cylinder after one step, along its axis (reference z from the bead centre).
# Published on /rig/profile. Arrays have equal length, ordered by z.

std_msgs/Header header
uint64 seq               # seq of the StretchCommand this profile answers
float64[] z              # current axial position [a]
float64[] radius         # current surface radius [a]
float64[] stretch        # on-axis stretch lambda(z) = dz/dZ
float64[] pressure       # pressure on the axis [mu]; empty when the model has none
