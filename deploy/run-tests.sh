#!/bin/sh
# The whole test suite on a fresh Debian 12 machine: install packages (with the independent
# readers the tests use), build everything, run every test.
set -eu
cd "$(dirname "$0")/.."
./deploy/install-deps.sh --test
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DMMT_BUILD_TESTS=ON -DMMT_BUILD_BENCH=ON
cmake --build build --parallel "$(nproc)"
ctest --test-dir build --output-on-failure --parallel "$(nproc)"
