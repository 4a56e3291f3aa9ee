#!/bin/sh
# The main job on a fresh Debian 12 machine: install packages, build, make the mouse phantom,
# mesh it in-process, write the meshes and a picture of them, print a summary.
set -eu
cd "$(dirname "$0")/.."
./deploy/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DMMT_BUILD_TESTS=OFF -DMMT_BUILD_BENCH=OFF
cmake --build build --parallel "$(nproc)" --target mmt
mkdir -p build/demo
./build/client/mmt phantom mouse build/demo/mouse.nii.gz
./build/client/mmt mesh build/demo/mouse.nii.gz \
  --surface build/demo/mouse_interfaces.vtu \
  --region-surfaces build/demo/mouse_regions \
  --report build/demo/mouse_report.json \
  --preview build/demo/mouse_preview.png --preview-cut y
echo "meshes in build/demo; a picture of them (3-D view cut open, slices with the mesh, legend)"
echo "in build/demo/mouse_preview.png (mmt render draws PNG, SVG or PDF of any .vtu mmt writes)"
