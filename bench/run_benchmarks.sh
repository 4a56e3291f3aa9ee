#!/bin/sh
# Benchmarks against the anchors of DESIGN.md section 5, measured in the same run:
#   surfaces against VTK's vtkDiscreteFlyingEdges3D, volume meshes against CGAL Mesh_3,
#   FE meshes (--fe-volume) against CGAL Mesh_3's rate, smoothing and simplification against VTK's windowed sinc and quadric decimation,
#   pictures against making the mesh drawn, the service on loopback against in-process runs.
#   bench/run_benchmarks.sh [BUILD_DIR]    (default: build)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-$here/../build}
data=$here/../../shared/data
mkdir -p "$build/bench-data"
"$build/client/mmt" phantom mouse "$build/bench-data/mouse256.nii.gz" --size 256 -q
"$build/client/mmt" phantom mouse "$build/bench-data/mouse128.nii.gz" --size 128 -q
volumes="$build/bench-data/mouse256.nii.gz"
[ -f "$data/mcxlab_colin27.nii.gz" ] && volumes="$volumes $data/mcxlab_colin27.nii.gz"
echo "== surfaces"
/usr/bin/python3 "$here/surface_vs_vtk.py" "$build" $volumes
echo
echo "== volume meshes"
/usr/bin/python3 "$here/volume_vs_cgal.py" "$build" $volumes --cgal "$build/bench-data/mouse128.nii.gz"
echo
echo "== FE meshes"
/usr/bin/python3 "$here/fe_vs_cgal.py" "$build" "$build/bench-data/mouse128.nii.gz"
echo
echo "== smoothing and simplification"
/usr/bin/python3 "$here/smooth_simplify_vs_vtk.py" "$build" "$build/bench-data/mouse128.nii.gz"
[ -f "$data/mcxlab_colin27.nii.gz" ] &&
  /usr/bin/python3 "$here/smooth_simplify_vs_vtk.py" "$build" "$data/mcxlab_colin27.nii.gz" --downsample 2
echo
echo "== pictures"
/usr/bin/python3 "$here/render_bench.py" "$build"
echo
echo "== the service on loopback"
/usr/bin/python3 "$here/service_bench.py" "$build"
exit 0
