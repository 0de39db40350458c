#!/usr/bin/env bash
# Regenerates the type stubs of servoloop._core (python/servoloop/_core/*.pyi) from the built
# extension in .venv; tests/python/test_stubs.py fails when a bound name is missing from them.
set -euo pipefail
cd "$(dirname "$(readlink -f "$0")")/.."
.venv/bin/python -m pip install -q pybind11-stubgen
out=$(mktemp -d)
.venv/bin/pybind11-stubgen servoloop._core -o "$out"
cp "$out"/servoloop/_core/*.pyi python/servoloop/_core/
rm -rf "$out"
