#!/bin/sh
# Runs each fuzz target for SECONDS (default 60) from its checked-in seed corpus; new inputs go
# to BUILD/fuzz-corpus/, crashes to BUILD/fuzz-crashes/. Exits non-zero on the first failure.
# The per-input timeout is generous: coverage instrumentation (trace-cmp) slows the
# simplifier's inner loops some 200 times, so an input of 0.03 s in Release can take 6 s here.
#   tests/fuzz/run_fuzzers.sh BUILD_DIR [SECONDS]
set -eu
build=$1
seconds=${2:-60}
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$build/fuzz-crashes"
for target in request_stream mesh; do
  mkdir -p "$build/fuzz-corpus/$target"
  echo "fuzzing ${target} for ${seconds} s"
  "$build/tests/fuzz/${target}_fuzzer" -max_total_time="$seconds" -timeout=300 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$build/fuzz-crashes/${target}-" \
    "$build/fuzz-corpus/$target" "$here/corpus/$target" 2>&1 | tail -n 12
  # tail hides the fuzzer's status: a crash leaves an artifact.
  if ls "$build/fuzz-crashes/${target}-"* >/dev/null 2>&1; then
    echo "fuzzing ${target} found a failure: $(ls "$build/fuzz-crashes/${target}-"*)" >&2
    exit 1
  fi
done
