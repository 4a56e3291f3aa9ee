#!/bin/sh
# Benchmarks against the anchors of DESIGN.md section 5, measured in the same run.
#   bench/run_benchmarks.sh [BUILD_DIR]    (default: build)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-$here/../build}
data=$here/../../shared/data
mkdir -p "$build/bench-data"
"$build/client/mmt" phantom mouse "$build/bench-data/mouse256.nii.gz" --size 256 -q
volumes="$build/bench-data/mouse256.nii.gz"
[ -f "$data/mcxlab_colin27.nii.gz" ] && volumes="$volumes $data/mcxlab_colin27.nii.gz"
/usr/bin/python3 "$here/surface_vs_vtk.py" "$build" $volumes
