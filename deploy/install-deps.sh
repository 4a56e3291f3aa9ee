#!/bin/sh
# Installs the Debian 12 packages mmt needs.
#   deploy/install-deps.sh          build and run (compilers, CMake, libraries)
#   deploy/install-deps.sh --test   also what the test suite and benchmarks use
# Runs apt-get as root (through sudo when not root).
set -eu
packages="build-essential cmake pkg-config git ca-certificates
  libabsl-dev libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc
  libspdlog-dev libopenmesh-dev libinsighttoolkit5-dev libcli11-dev nlohmann-json3-dev
  libcairo2-dev zlib1g-dev libbz2-dev libzstd-dev libgtest-dev libgmock-dev libbenchmark-dev prometheus-cpp-dev
  libtet1.5-dev"
if [ "${1:-}" = "--test" ]; then
  packages="$packages libcgal-dev python3 python3-numpy python3-meshio python3-vtk9
    python3-grpcio python3-grpc-tools python3-nibabel python3-zstandard openssl clang libclang-rt-14-dev
    python3-cairosvg poppler-utils python3-pygalmesh"
fi
sudo=""
if [ "$(id -u)" != 0 ]; then
  if command -v sudo >/dev/null 2>&1; then sudo=sudo; else
    echo "install-deps.sh: run as root (apt-get needs it)" >&2; exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
# shellcheck disable=SC2086
$sudo apt-get install -y -q --no-install-recommends $packages
