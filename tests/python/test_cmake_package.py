"""A C++ user can find_package(servoloop) and link servoloop::servoloop from an install."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def build_tree() -> Path:
    """The CMake tree tools/setup.sh builds (override with SERVOLOOP_BUILD_DIR)."""
    tree = Path(os.environ.get("SERVOLOOP_BUILD_DIR", REPO / "build" / "py"))
    assert (tree / "CMakeCache.txt").exists(), f"no CMake build tree at {tree}: run tools/setup.sh first"
    return tree


def test_installed_package_config_builds_and_links_a_consumer(tmp_path):
    cmake = shutil.which("cmake")
    assert cmake, "cmake is required"
    prefix = tmp_path / "prefix"
    subprocess.run([cmake, "--install", str(build_tree()), "--component", "dev", "--prefix", str(prefix)],
                   check=True, capture_output=True, text=True)
    assert (prefix / "include" / "servoloop" / "control" / "pid.hpp").exists()
    config = list(prefix.glob("lib*/cmake/servoloop/servoloopConfig.cmake"))
    assert config, "servoloopConfig.cmake installed"
    build = tmp_path / "consumer"
    subprocess.run([cmake, "-S", str(REPO / "examples" / "cpp_consumer"), "-B", str(build),
                    f"-DCMAKE_PREFIX_PATH={prefix}", "-DCMAKE_BUILD_TYPE=Release"],
                   check=True, capture_output=True, text=True)
    subprocess.run([cmake, "--build", str(build), "-j2"], check=True, capture_output=True, text=True)
    proc = subprocess.run([str(build / "consumer")], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "u=1.500 frames=1 id=3 len=8" in proc.stdout
