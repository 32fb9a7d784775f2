#!/usr/bin/env bash
# Run the smoke test: subscriber and publisher as two processes in ONE loopback-only
# network namespace (tools/lo-netns; two separate calls would not see each other).
#   usage: tools/ros_smoke/run.sh [VENV]      (default: $ROS_VENV or target/ros-venv)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)
venv="${1:-${ROS_VENV:-$repo/target/ros-venv}}"
lo_netns="${LO_NETNS:-$repo/tools/lo-netns}"
exec "$lo_netns" env ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST bash -c '
  . "$1/setup.sh"
  python "$2/subscriber.py" & sub=$!
  timeout 40 python "$2/publisher.py"; pub_rc=$?
  wait $sub; sub_rc=$?
  echo "publisher rc=$pub_rc subscriber rc=$sub_rc"
  [ $pub_rc = 0 ] && [ $sub_rc = 0 ]' smoke "$venv" "$here"
