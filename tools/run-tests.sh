#!/usr/bin/env bash
# Every test of both languages, after tools/setup.sh has built build/py and .venv:
#   1. C++ unit tests (GoogleTest under ctest), from the build pip made (warnings as errors);
#   2. Python tests (pytest, tests/python) against the installed package;
#   3. inside the vcan harness: the C++ CAN tests that need vcan, and the vcan integration
#      tests (pytest, tests/vcan): real SocketCAN, simulator and daemon as separate processes;
#   4. the C++ tests again under ASan+UBSan (all areas but lti, whose tests are long at -O1; its
#      code still runs there through the daemon tests; the daemon's input fuzzing runs a slice
#      there, docs/fuzzing.md), and the threaded ones (core, rt, daemon) under TSan.
# Set SERVOLOOP_SKIP_SANITIZERS=1 to skip 4 while iterating. Results: build/test-results/*.xml,
# summed up in the last line.
set -uo pipefail
cd "$(dirname "$(readlink -f "$0")")/.."
results=build/test-results
rm -rf "$results" && mkdir -p "$results"
py=.venv/bin/python
failed=()

step() { printf '\n\033[1m== %s\033[0m\n' "$*"; }
run() { local name=$1; shift; "$@" || failed+=("$name"); }

step "C++ unit tests (ctest)"
run ctest ctest --test-dir build/py -L cpp --output-on-failure -j2 --output-junit "$PWD/$results/ctest.xml"

step "Python tests (pytest tests/python)"
run pytest "$py" -m pytest tests/python -q -p no:cacheprovider --junitxml="$results/pytest.xml"

step "C++ tests that need vcan (ctest -L can, inside the vcan harness)"
run vcan-cpp tools/vcan-run --count 2 --timeout 600 -- ctest --test-dir build/py -L can --output-on-failure \
  --output-junit "$PWD/$results/ctest-vcan.xml"

step "vcan integration tests (pytest tests/vcan, inside the vcan harness)"
run vcan tools/vcan-run --count 2 --timeout 1200 -- "$py" -m pytest tests/vcan -q -p no:cacheprovider \
  --junitxml="$results/vcan.xml"

if [ "${SERVOLOOP_SKIP_SANITIZERS:-0}" != 1 ]; then
  # Every area whose code meets bad input or runs in the loop; lti (dense linear algebra,
  # the slowest to compile by far) is left out to keep the suite near 20 minutes on 2 cores.
  asan_areas=(core can control dynamics drivers sim rt daemon system)
  step "C++ unit tests under ASan + UBSan (${asan_areas[*]})"
  run asan-build cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
    -DSERVOLOOP_WERROR=ON -DSERVOLOOP_SANITIZE=address,undefined -DSERVOLOOP_BUILD_APPS=OFF \
    -DSERVOLOOP_BUILD_PYTHON=OFF >/dev/null
  run asan-build cmake --build build/asan -j2 --target "${asan_areas[@]/#/test_}"
  run asan ctest --test-dir build/asan -L "^($(IFS='|'; echo "${asan_areas[*]}"))\$" --output-on-failure -j2 \
    --output-junit "$PWD/$results/asan.xml"

  # The daemon's threads (control thread, control server, signal thread: DaemonThreads.*) too;
  # its input fuzzing is one thread and runs under ASan above, so it is left out here.
  step "threaded C++ tests under TSan (core, rt, daemon)"
  run tsan-build cmake -S . -B build/tsan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" -DSERVOLOOP_WERROR=ON \
    -DSERVOLOOP_SANITIZE=thread -DSERVOLOOP_BUILD_APPS=OFF -DSERVOLOOP_BUILD_PYTHON=OFF >/dev/null
  run tsan-build cmake --build build/tsan -j2 --target test_core test_rt test_daemon
  run tsan ctest --test-dir build/tsan -L 'core|rt|daemon' -E '^FuzzInputs[.]' --output-on-failure \
    --output-junit "$PWD/$results/tsan.xml"
fi

step "summary"
"$py" tools/junit_summary.py "$results"/*.xml
if [ ${#failed[@]} -ne 0 ]; then
  echo "failed steps: ${failed[*]}"
  exit 1
fi
