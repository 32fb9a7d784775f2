#!/usr/bin/env bash
# Make the Python venv the bag tests verify recordings with (third-party readers):
# mcap + mcap-ros2-support (the MCAP reference library and its ros2msg/CDR decoder) and
# rosbags (a rosbag2 reader: metadata.yaml, AnyReader, Kilted typestore), and the Rerun viewer
# (rerun-sdk 0.36.3, matching the crate) for `rerun mcap check --full`.
#
#   usage: tools/bag-python-env.sh [VENV]        (default: $BAG_VENV or target/bag-venv)
#
# Idempotent; needs python3 (3.9+) with venv and PyPI. Opens no DDS participant.
set -euo pipefail

script_dir=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$script_dir/.." && pwd)
venv="${1:-${BAG_VENV:-$repo/target/bag-venv}}"
python="${PYTHON:-python3}"
mkdir -p "$(dirname "$venv")"

requirements='
mcap==1.6.0
mcap-ros2-support==0.6.0
rosbags==0.11.9
rerun-sdk==0.36.3
'

log() { printf '[bag-python-env] %s\n' "$*" >&2; }

if [ ! -x "$venv/bin/python" ]; then
    log "creating $venv"
    if ! "$python" -m venv "$venv" 2>/dev/null; then
        log "python3 -m venv failed; installing python3-venv"
        apt-get update -qq && apt-get install -y -qq python3-venv
        "$python" -m venv "$venv"
    fi
fi
log "installing $(echo $requirements)"
# shellcheck disable=SC2086
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check $requirements
"$venv/bin/python" -c 'import mcap, mcap_ros2, rosbags.highlevel, rosbags.typesys'
"$venv/bin/rerun" --version >/dev/null
# The tests rebuild the venv when this script changes: the stamp is a copy of it.
cp "$script_dir/bag-python-env.sh" "$venv/.stretch-rig-provisioned"
log "ready: $venv"
