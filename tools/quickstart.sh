#!/usr/bin/env bash
# The two Quick start commands of README.md:
#   tools/quickstart.sh demo   set up what is missing, then run the demo on the simulated robot
#   tools/quickstart.sh test   set up what is missing, then run every test (tools/run-tests.sh)
set -euo pipefail
cd "$(dirname "$(readlink -f "$0")")/.."
case "${1:-}" in
  demo) tools/setup.sh && exec .venv/bin/servoloop demo "${@:2}" ;;
  test) tools/setup.sh && exec tools/run-tests.sh "${@:2}" ;;
  *) echo "usage: tools/quickstart.sh demo|test" >&2; exit 2 ;;
esac
