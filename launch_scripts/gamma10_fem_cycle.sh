#!/usr/bin/env bash
# Launch description: the Gamma = 10 stretch cycle with the axisymmetric FEM (a cylinder of 40 a, Q2/P1-disc, 2 x 40 elements)
# as the solver's fidelity: the finite walls delay the loading jump, drop the bead early before
# lambda2 and publish the shape on /rig/profile. Loopback only; Ctrl-C stops both processes.
#   usage: launch_scripts/gamma10_fem_cycle.sh [extra stretch-rig launch options]
set -euo pipefail
cd "$(dirname "$0")/.."
exec cargo run --release --quiet -- launch --localhost-only \
  --gamma 10 --model fem \
  --protocol 'cycle:min:5:0.05' "$@"
