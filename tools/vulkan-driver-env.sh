#!/usr/bin/env bash
# Provide a CPU Vulkan driver (Mesa's lavapipe) for the headless Rerun render test without
# installing anything system-wide: downloads Debian's mesa-vulkan-drivers and libvulkan1, and
# those of their dependencies this machine lacks (`apt-get download`), unpacks them into DIR
# (`dpkg -x`), and writes DIR/vulkan.env, the environment that points the Vulkan loader at the
# copy (VK_ICD_FILENAMES, VK_DRIVER_FILES, LD_LIBRARY_PATH).
#
#   usage: tools/vulkan-driver-env.sh [DIR]        (default: $VULKAN_DRIVER_DIR or target/vulkan-driver)
#
# The tests call it (tests/common, `vulkan_env`) when the machine has no lavapipe of its own.
# Idempotent; needs apt-get and dpkg (Debian or Ubuntu) and the package mirror; runs
# `apt-get update` first only when apt has no package lists (that needs root). Opens no DDS
# participant.
set -euo pipefail

script_dir=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$script_dir/.." && pwd)
dir="${1:-${VULKAN_DRIVER_DIR:-$repo/target/vulkan-driver}}"
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
root="$dir/root"
debs="$dir/debs"

log() { printf '[vulkan-driver-env] %s\n' "$*" >&2; }

rm -f "$dir/.stretch-rig-provisioned" "$dir/vulkan.env"
rm -rf "$root" "$debs"
mkdir -p "$root" "$debs"

if ! apt-cache show mesa-vulkan-drivers >/dev/null 2>&1; then
    log "apt has no package lists: apt-get update"
    apt-get update -qq
fi

installed() {
    [ "$(dpkg-query -W -f='${db:Status-Status}' "$1" 2>/dev/null)" = installed ]
}

# The two packages themselves always (the system's copy may be incomplete or hidden), then the
# dependencies not installed here, transitively. Python is left out: mesa-vulkan-drivers needs it
# only for its overlay-control script.
queue=(mesa-vulkan-drivers libvulkan1)
declare -A seen=([mesa-vulkan-drivers]=1 [libvulkan1]=1)
wanted=()
while [ ${#queue[@]} -gt 0 ]; do
    pkg=${queue[0]}
    queue=("${queue[@]:1}")
    wanted+=("$pkg")
    deps=$(apt-cache depends --no-recommends --no-suggests --no-conflicts --no-breaks \
        --no-replaces --no-enhances "$pkg" |
        sed -n 's/^ *|\{0,1\}\(Pre\)\{0,1\}Depends: \([^<][^ ]*\)$/\2/p' | sed 's/:.*//' | sort -u)
    for dep in $deps; do
        case $dep in python3*) continue ;; esac
        [ -n "${seen[$dep]:-}" ] && continue
        seen[$dep]=1
        installed "$dep" || queue+=("$dep")
    done
done

log "downloading ${wanted[*]}"
(cd "$debs" && apt-get download -q "${wanted[@]}" 2>&1 | grep -v 'unsandboxed as root' >&2 || true)
for pkg in "${wanted[@]}"; do
    ls "$debs/${pkg}_"*.deb >/dev/null 2>&1 || { log "apt-get download $pkg failed"; exit 1; }
done
for deb in "$debs"/*.deb; do
    dpkg -x "$deb" "$root"
done

icd=$(ls "$root"/usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n 1)
[ -n "$icd" ] || { log "no lavapipe ICD (lvp_icd.*.json) in mesa-vulkan-drivers"; exit 1; }
library=$(sed -n 's/.*"library_path": *"\([^"]*\)".*/\1/p' "$icd")
[ -f "$root$library" ] || { log "the ICD names $library, which the package does not hold"; exit 1; }
libdir=$(dirname "$root$library")
[ -e "$libdir/libvulkan.so.1" ] || { log "no libvulkan.so.1 in $libdir"; exit 1; }
sed "s|\"library_path\": *\"|&$root|" "$icd" > "$dir/lvp_icd.json"

cat > "$dir/vulkan.env" <<EOF
VK_ICD_FILENAMES=$dir/lvp_icd.json
VK_DRIVER_FILES=$dir/lvp_icd.json
LD_LIBRARY_PATH=$libdir
EOF
rm -rf "$debs"
# The tests re-provision when this script changes: the stamp is a copy of it.
cp "$script_dir/vulkan-driver-env.sh" "$dir/.stretch-rig-provisioned"
log "ready: $dir (${wanted[*]})"
