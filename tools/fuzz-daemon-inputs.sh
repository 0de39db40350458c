#!/usr/bin/env bash
# The daemon's input-fuzzing campaign (docs/fuzzing.md): the control socket's request handler and
# the config loader, 1,000,000 inputs each by default, under ASan + UBSan. The build tree is
# build/fuzz, configured as tools/run-tests.sh configures build/asan but its own, so a campaign
# never races the suite's sanitizer build. Both parsers run at once, one process each.
#   tools/fuzz-daemon-inputs.sh [INPUTS [SEED]]   SEED defaults to the test's (tests/cpp/daemon/test_fuzz_inputs.cpp)
# Prints the machine, then each parser's [fuzz] figures: inputs, seed, time, rate, accepted/refused.
# A failing input is printed escaped with its index; a crash writes the input in flight to
# build/fuzz/fuzz-crash-<parser>.bin.
set -euo pipefail
cd "$(dirname "$(readlink -f "$0")")/.."
export SERVOLOOP_FUZZ_INPUTS=${1:-1000000}
# UBSan aborts (rather than exits) on its first report, so the input in flight is written out.
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-abort_on_error=1:print_stacktrace=1}
if [ -n "${2:-}" ]; then export SERVOLOOP_FUZZ_SEED=$2; fi
build=build/fuzz

cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" -DSERVOLOOP_WERROR=ON \
  -DSERVOLOOP_SANITIZE=address,undefined -DSERVOLOOP_BUILD_APPS=OFF -DSERVOLOOP_BUILD_PYTHON=OFF >/dev/null
cmake --build "$build" -j2 --target test_daemon

echo "== $(date -u '+%F %T UTC'), $(nproc) CPUs:$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2), $SERVOLOOP_FUZZ_INPUTS inputs per parser"
pids=()
for test in ControlRequests ConfigText; do
  (cd "$build" && exec tests/cpp/test_daemon --gtest_filter="FuzzInputs.${test}*" --gtest_brief=1 >"fuzz-$test.log" 2>&1) &
  pids+=($!)
done
status=0
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
for test in ControlRequests ConfigText; do
  grep -E '^\[fuzz\]|Failure|died on|input #|ERROR' "$build/fuzz-$test.log" || true
done
[ $status -eq 0 ] && echo "== no failure" || echo "== FAILED: see $build/fuzz-*.log"
exit $status
