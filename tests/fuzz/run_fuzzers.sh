#!/bin/sh
# Runs each fuzz target for SECONDS (default 60) from its checked-in seed corpus; new inputs go
# to BUILD/fuzz-corpus/, findings to BUILD/fuzz-crashes/. Exits non-zero on the first failure:
# a crash, sanitizer report, leak, timeout or out-of-memory (libFuzzer's exit status). Slow
# units (over 10 s, saved as slow-unit-*) are reported, not failures.
# The per-input timeout is generous: coverage instrumentation (trace-cmp) slows the
# simplifier's inner loops some 200 times, so an input of 0.03 s in Release can take 6 s here.
#   tests/fuzz/run_fuzzers.sh BUILD_DIR [SECONDS]
set -eu
build=$1
seconds=${2:-60}
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$build/fuzz-crashes"
for target in request_stream mesh image_check; do
  mkdir -p "$build/fuzz-corpus/$target"
  echo "fuzzing ${target} for ${seconds} s"
  log="$build/fuzz-${target}.log"
  status=0
  "$build/tests/fuzz/${target}_fuzzer" -max_total_time="$seconds" -timeout=300 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$build/fuzz-crashes/${target}-" \
    "$build/fuzz-corpus/$target" "$here/corpus/$target" >"$log" 2>&1 || status=$?
  tail -n 12 "$log"
  for slow in "$build/fuzz-crashes/${target}-slow-unit-"*; do
    [ -e "$slow" ] && echo "slow unit (not a failure): $slow"
  done
  if [ "$status" -ne 0 ]; then
    echo "fuzzing ${target} failed (exit ${status}); the log: ${log}; findings:" >&2
    ls "$build/fuzz-crashes/" >&2
    exit 1
  fi
done
