#!/usr/bin/env bash
# Sets up what is missing on a Debian/Ubuntu machine (root or sudo) and builds servoloop:
#   1. the Debian packages below (only those not installed yet; apt-get update once),
#   2. a venv in .venv with the Python build and test dependencies,
#   3. `pip install .` of servoloop into it: the C++ library, servoloop._core, servoloopd,
#      servoloop-sim and the `servoloop` CLI. The CMake build tree stays in build/py (with the
#      C++ unit tests, warnings as errors) so rebuilds are incremental and ctest can run there.
# Idempotent: a second run only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$(readlink -f "$0")")/.."

DEBIAN_PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  python3 python3-dev python3-venv python3-pip
  libeigen3-dev libgtest-dev libgmock-dev nlohmann-json3-dev libtomlplusplus-dev libtinyxml2-dev
  can-utils iproute2 kmod user-mode-linux systemd
)
PYTHON_BUILD=("scikit-build-core>=0.10" "pybind11>=2.12" "cmeel-eigen>=3.4")
PYTHON_TEST=("pytest>=7" "python-can>=4.2" "cantools>=39" "matplotlib>=3.5" "simple-pid>=2" "numpy>=1.22"
             "scipy>=1.9" "control>=0.9.4" "ruckig>=0.9" "canopen>=2.2" "pin>=3"
             "mcap>=1.1" "pyarrow>=10" "rich>=12" "jsonschema>=4")

log() { printf '\033[1msetup:\033[0m %s\n' "$*"; }

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi
}

install_debian_packages() {
  local missing=()
  for p in "${DEBIAN_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    log "Debian packages: all present"
    return
  fi
  log "installing Debian packages: ${missing[*]}"
  as_root env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

make_venv() {
  if [ ! -x .venv/bin/python ]; then
    log "creating .venv"
    python3 -m venv .venv
  fi
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q "${PYTHON_BUILD[@]}" "${PYTHON_TEST[@]}"
}

install_servoloop() {
  log "building and installing servoloop into .venv (build tree: build/py)"
  # CMAKE_ARGS would leak a caller's settings into the wheel build; this build is fully specified.
  env -u CMAKE_ARGS .venv/bin/python -m pip install -q --no-build-isolation \
    -C build-dir=build/py \
    -C cmake.define.SERVOLOOP_BUILD_TESTS=ON \
    -C cmake.define.SERVOLOOP_WERROR=ON \
    -C cmake.args=-GNinja \
    .
}

install_debian_packages
make_venv
install_servoloop
log "done: .venv/bin/servoloop, .venv/bin/servoloopd, .venv/bin/servoloop-sim"
