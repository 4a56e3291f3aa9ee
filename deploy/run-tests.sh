#!/bin/sh
# The whole test suite on a fresh Debian 12 machine: install packages (with the independent
# readers the tests use), build, run every test; then the reliability suite: the whole suite
# again under AddressSanitizer + UndefinedBehaviorSanitizer, the service tests under
# ThreadSanitizer, and each libFuzzer target for a bounded time.
#   deploy/run-tests.sh            all of it (CI)
#   deploy/run-tests.sh --quick    the Release build and its suite only
# MMT_FUZZ_SECONDS (default 20): how long each fuzz target runs.
set -eu
cd "$(dirname "$0")/.."
quick=false
[ "${1:-}" = "--quick" ] && quick=true
jobs=$(nproc)
here=$(pwd)
start=$(date +%s)
stage() { echo "== $1 (at $(( $(date +%s) - start )) s)"; }  # each stage's start, for timing CI
./deploy/install-deps.sh --test

stage "Release build, whole suite"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DMMT_BUILD_TESTS=ON -DMMT_BUILD_BENCH=ON
cmake --build build --parallel "$jobs"
stage "Release tests"
ctest --test-dir build --output-on-failure --parallel "$jobs"
$quick && exit 0

# Sanitized builds: -O1, assertions on, any report fails its test. Each library compiles as
# unity sources (a third less compiler time: the gRPC, Protobuf and Abseil headers are
# instantiated once per library, not once per file); the Release build above stays one object
# per file, so a file that misses an include still fails there.
sanitized() {  # DIR SANITIZERS [cmake args]
  dir=$1 sanitizers=$2
  shift 2
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=Sanitize -DCMAKE_CXX_FLAGS_SANITIZE=-O1 \
    -DCMAKE_C_FLAGS_SANITIZE=-O1 -DMMT_SANITIZE="$sanitizers" -DMMT_BUILD_BENCH=OFF \
    -DCMAKE_UNITY_BUILD=ON "$@"
}
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0
export LSAN_OPTIONS="suppressions=$here/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS=print_stacktrace=1
export TSAN_OPTIONS="suppressions=$here/tests/sanitizers/tsan.supp:ignore_noninstrumented_modules=1:halt_on_error=1"

stage "AddressSanitizer + UndefinedBehaviorSanitizer, whole suite but its slowest runs"
sanitized build-asan address,undefined
cmake --build build-asan --parallel "$jobs"
# The load test and the large real volumes run the same code paths as the smaller tests, at a
# size that takes minutes under ASan; they run in the Release suite above, as do the largest
# cases of some tests (tests/test_support.h, kSanitizedBuild). The client subprocess's FE run
# through a server adds no code path that Service.FeMeshesFromTheServerEqualLocalOnes and
# Cli.FeMeshPerLevel do not run. The Python checks (independent readers of the files, the
# Python client, the picture readers) drive the same CLI writers and server paths as the C++
# Cli, Io, Render and Service tests here; under ASan they took a minute of test time. (The FE
# tests run: TetGen's children are forked from one thread, see core/fe/tetrahedral_mesher.cc.)
stage "AddressSanitizer tests"
ctest --test-dir build-asan --output-on-failure --parallel "$jobs" -LE image --timeout 1200 \
  -E '^LoadTest\.|SharedData\.RealVolumeIsMeshedSeamlessly/.*colin27|HausdorffDistanceAtMostOneVoxelOnTheMouse|^Service\.CommandLineRemoteFeRun|^(python_client|independent_readers|render_readers)$'

stage "ThreadSanitizer, service, security and scale-out tests"
sanitized build-tsan thread
cmake --build build-tsan --parallel "$jobs" --target service_test security_test scale_out_test
# Scale-out's file comparison is a plain client run per option set, and the command-line
# runs through a server repeat the in-process comparisons with a client subprocess (both run
# in the builds above); the rest races threads.
stage "ThreadSanitizer tests"
ctest --test-dir build-tsan --output-on-failure --parallel "$jobs" --timeout 1200 \
  -R '^(Service|Security)\.|^ScaleOut\.(Awkward|AFailing|Servers)' -E '^Service\.CommandLineRemote'

stage "libFuzzer targets, ${MMT_FUZZ_SECONDS:-20} s each"
CC=clang CXX=clang++ sanitized build-fuzz address,undefined,fuzzer-no-link \
  -DMMT_BUILD_TESTS=OFF -DMMT_BUILD_FUZZERS=ON
cmake --build build-fuzz --parallel "$jobs" --target request_stream_fuzzer mesh_fuzzer image_check_fuzzer
stage "fuzzing"
tests/fuzz/run_fuzzers.sh build-fuzz "${MMT_FUZZ_SECONDS:-20}"
stage "all passed"
