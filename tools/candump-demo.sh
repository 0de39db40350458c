#!/usr/bin/env bash
# Captures the frames of a demo-like run with can-utils' candump (docs/daemon.md "On the wire").
# Run inside the harness after tools/setup.sh:  tools/vcan-run -- tools/candump-demo.sh
set -euo pipefail
here=$(dirname "$(readlink -f "$0")")
bin="$here/../.venv/bin"
work=$(mktemp -d)
sock="${SERVOLOOP_RUNTIME_DIR:-$work}/candump-demo.sock"
"$bin/python" - "$work/demo.toml" "$sock" "$work/telemetry.csv" <<'PY'
import sys
from servoloop.demo import demo_config
open(sys.argv[1], "w").write(demo_config(sys.argv[2], sys.argv[3]))
PY
motor=$("$bin/python" -c "from servoloop.demo import SIM_MOTOR; print(SIM_MOTOR)")
"$bin/servoloop-sim" --bus vcan0 --motor "$motor" >/dev/null &
sim=$!
sleep 0.5
"$bin/servoloopd" --config "$work/demo.toml" >/dev/null &
daemon=$!
"$bin/python" -c "from servoloop.client import wait_for_socket; wait_for_socket('$sock', 20)"
echo "# holding at 0 rad"
candump -n 8 -t d -x vcan0
candump -n 3000 -t d -x vcan0 > "$work/step.txt" &
dump=$!
"$bin/servoloop" set --socket "$sock" joint1 1.0
wait $dump
echo "# right after the step to 1 rad"
# the first frames whose command differs from the hold command
awk '/ 001 / && !/7F FF 7F F0 00 00 08 04/ {on=1} on' "$work/step.txt" | head -16 || true
sleep 1.5
echo "# settled"
candump -n 4 -t d -x vcan0
kill -TERM $daemon; wait $daemon || true
kill -TERM $sim; wait $sim || true
rm -rf "$work"
