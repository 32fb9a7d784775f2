#!/usr/bin/env bash
# Make the Python venv the 60-digit theory references are generated with: mpmath only.
#
#   usage: tools/reference-python-env.sh [VENV]     (default: $REFERENCE_VENV or target/reference-venv)
#   then:  VENV/bin/python tests/reference/material_reference.py
#          VENV/bin/python tests/reference/theory_reference.py > tests/data/theory_reference.csv
#
# The CSVs in tests/data/ are committed and the tests only read them, so `cargo test` needs no
# Python; this is for regenerating them on a fresh machine. Idempotent; needs python3 with venv
# and PyPI.
set -euo pipefail

script_dir=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$script_dir/.." && pwd)
venv="${1:-${REFERENCE_VENV:-$repo/target/reference-venv}}"
python="${PYTHON:-python3}"
mkdir -p "$(dirname "$venv")"

log() { printf '[reference-python-env] %s\n' "$*" >&2; }

if [ ! -x "$venv/bin/python" ]; then
    log "creating $venv"
    "$python" -m venv "$venv"
fi
log "installing mpmath==1.3.0"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check mpmath==1.3.0
"$venv/bin/python" -c 'import mpmath; assert mpmath.__version__ == "1.3.0"'
log "ready: $venv"
