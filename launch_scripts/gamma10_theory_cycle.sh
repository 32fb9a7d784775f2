#!/usr/bin/env bash
# Launch description: the paper's Fig. 3c stretch cycle at Gamma = 10 with the closed-form theory
# as the solver's fidelity. Two processes (solver, rig) on the ROS 2 graph, loopback only; the
# rig prints one CSV row per answered command. Ctrl-C stops both cleanly.
#   usage: launch_scripts/gamma10_theory_cycle.sh [extra stretch-rig launch options]
set -euo pipefail
cd "$(dirname "$0")/.."
exec cargo run --release --quiet -- launch --localhost-only \
  --gamma 10 --model theory \
  --protocol 'cycle:min:5:0.05' "$@"
