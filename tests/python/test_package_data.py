"""What the package installs beyond code: share/ (DBC, EDS, systemd unit) found from the installed
package (importlib.resources) and from the installed CMake package (servoloop_DATA_DIR), the
LICENSE and metadata; and what configure says when a C++ dependency is missing."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata
from pathlib import Path

import cantools
import pytest

import servoloop
from servoloop import resources

REPO = Path(__file__).resolve().parents[2]
SHARE = REPO / "share"
CMAKE = shutil.which("cmake")


def repo_data_files() -> list[str]:
    names = sorted(str(p.relative_to(SHARE)) for p in SHARE.rglob("*") if p.is_file())
    assert {"dbc/odrive-cansimple-0.6.dbc", "eds/servoloop-sim-cia402.eds", "systemd/servoloopd.service"} <= set(names)
    return names


def test_installed_package_carries_share_and_finds_it():
    data = resources.data_dir()
    package = Path(servoloop.__file__).resolve().parent
    assert data.resolve() == package / "share" != SHARE.resolve()  # the install, not the repository
    for name in repo_data_files():
        assert resources.path(name).read_bytes() == (SHARE / name).read_bytes(), name
    # a peer reads the installed DBC: cantools finds ODrive's heartbeat in it
    db = cantools.database.load_file(str(resources.path("dbc/odrive-cansimple-0.6.dbc")))
    assert any("Heartbeat" in m.name for m in db.messages)


def test_a_missing_data_file_is_named_with_what_is_there():
    with pytest.raises(FileNotFoundError, match=r"no data file 'dbc/nope.dbc' in .*odrive-cansimple-0.6.dbc"):
        resources.path("dbc/nope.dbc")


def test_metadata_license_and_dependencies():
    dist = metadata.distribution("servoloop")
    assert dist.version == re.search(r"project\(servoloop VERSION ([0-9.]+)", (REPO / "CMakeLists.txt").read_text()).group(1)
    meta = dist.metadata
    assert "License :: OSI Approved :: Apache Software License" in meta.get_all("Classifier")
    assert any(r.startswith("matplotlib") for r in dist.requires or []), dist.requires  # servoloop demo plots
    licenses = [f for f in dist.files or [] if f.name == "LICENSE"]
    assert licenses, "LICENSE in the installed dist-info"
    assert licenses[0].read_text() == (REPO / "LICENSE").read_text()
    assert (REPO / "LICENSE").read_text().lstrip().startswith("Apache License\n")


def build_tree() -> Path:
    """A configured and built CMake tree (tools/setup.sh's build/py; SERVOLOOP_BUILD_DIR overrides)."""
    tree = Path(os.environ.get("SERVOLOOP_BUILD_DIR", REPO / "build" / "py"))
    assert (tree / "CMakeCache.txt").exists(), f"no CMake build tree at {tree}: run tools/setup.sh first"
    return tree


def test_installed_cmake_package_exposes_the_data_dir(tmp_path):
    assert CMAKE, "cmake is required"
    prefix = tmp_path / "prefix"
    subprocess.run([CMAKE, "--install", str(build_tree()), "--component", "dev", "--prefix", str(prefix)],
                   check=True, capture_output=True, text=True)
    project = tmp_path / "user"
    project.mkdir()
    (project / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.22)\nproject(user LANGUAGES CXX)\n"
        "find_package(servoloop REQUIRED)\nmessage(STATUS \"DATA_DIR=${servoloop_DATA_DIR}\")\n")
    out = subprocess.run([CMAKE, "-S", str(project), "-B", str(tmp_path / "b"), f"-DCMAKE_PREFIX_PATH={prefix}"],
                         check=True, capture_output=True, text=True).stdout
    data_dir = Path(re.search(r"DATA_DIR=(.*)", out).group(1))
    assert data_dir == prefix / "share" / "servoloop"
    for name in repo_data_files():
        assert (data_dir / name).read_bytes() == (SHARE / name).read_bytes(), name


# --- configure with a dependency hidden ---------------------------------------------------

# Every C++ dependency cmake/Dependencies.cmake requires: the Debian package its message names, and
# the options under which it is needed (each configure is the library alone, or with the one part
# that needs it: seconds, not a build).
DEBIAN = {"Eigen3": "libeigen3-dev", "tomlplusplus": "libtomlplusplus-dev",
          "nlohmann_json": "nlohmann-json3-dev", "tinyxml2": "libtinyxml2-dev",
          "Python": "python3-dev", "pybind11": "pybind11-dev", "GTest": "libgtest-dev libgmock-dev"}
NEEDED_BY = {"Python": "-DSERVOLOOP_BUILD_PYTHON=ON", "pybind11": "-DSERVOLOOP_BUILD_PYTHON=ON",
             "GTest": "-DSERVOLOOP_BUILD_TESTS=ON"}
PYPI = {"Eigen3": "cmeel-eigen", "pybind11": "pybind11"}  # where the message names a PyPI package too


def configure(build: Path, *defines: str) -> subprocess.CompletedProcess:
    """Configure the library alone (no tests, apps or bindings unless defines ask): seconds."""
    return subprocess.run([CMAKE, "-S", str(REPO), "-B", str(build), "-DSERVOLOOP_BUILD_TESTS=OFF",
                           "-DSERVOLOOP_BUILD_APPS=OFF", f"-DPython_EXECUTABLE={sys.executable}", *defines],
                          capture_output=True, text=True, timeout=120)


def test_every_required_package_is_in_the_table():
    """A new servoloop_require() in cmake/Dependencies.cmake must be hidden by the test below too."""
    text = (REPO / "cmake" / "Dependencies.cmake").read_text()
    required = set(re.findall(r"^\s*servoloop_require\((\w+)", text, re.M))
    assert required == set(DEBIAN), sorted(required ^ set(DEBIAN))
    for pkg, deb in DEBIAN.items():
        assert deb.split()[0] in (REPO / "tools" / "setup.sh").read_text() or pkg == "pybind11", pkg


def test_configure_names_the_debian_package_of_a_missing_dependency(tmp_path):
    assert CMAKE, "cmake is required"

    def hidden(pkg: str) -> subprocess.CompletedProcess:
        extra = [NEEDED_BY[pkg]] if pkg in NEEDED_BY else []
        return configure(tmp_path / pkg, *extra, f"-DCMAKE_DISABLE_FIND_PACKAGE_{pkg}=ON")

    with ThreadPoolExecutor(max_workers=4) as pool:  # each stops at its find: about 1-3 s
        runs = dict(zip(DEBIAN, pool.map(hidden, DEBIAN)))
    for pkg, proc in runs.items():
        text = " ".join(proc.stderr.split())  # CMake wraps messages
        assert proc.returncode != 0, (pkg, proc.stdout)
        assert f"servoloop needs {pkg}" in text and f"apt-get install {DEBIAN[pkg]}" in text, (pkg, text)
        assert "Could not find a package configuration file" not in text, (pkg, text)  # ours, not CMake's
        if pkg in PYPI:  # the PyPI way, where there is one
            assert f"PyPI package {PYPI[pkg]}" in text, (pkg, text)


def test_configure_falls_back_to_cmeel_eigen(tmp_path):
    """With Debian's Eigen out of sight, the cmeel-eigen wheel of this Python is used."""
    if not any((Path(p) / "cmeel.prefix" / "share" / "eigen3").is_dir() for p in sys.path):
        pytest.skip("cmeel-eigen is not installed in this Python (pip install cmeel-eigen)")
    found = configure(tmp_path / "found")
    assert found.returncode == 0, found.stderr
    eigen_dir = re.search(r"^Eigen3_DIR:PATH=(.*)$", (tmp_path / "found" / "CMakeCache.txt").read_text(), re.M).group(1)
    if "cmeel.prefix" in eigen_dir:
        pytest.skip(f"no other Eigen here to hide ({eigen_dir})")
    proc = configure(tmp_path / "hidden", f"-DCMAKE_IGNORE_PATH={eigen_dir}")
    assert proc.returncode == 0, proc.stderr
    assert "Eigen3: from the PyPI package cmeel-eigen" in proc.stdout, proc.stdout
    fallback = re.search(r"^Eigen3_DIR:PATH=(.*)$", (tmp_path / "hidden" / "CMakeCache.txt").read_text(), re.M).group(1)
    assert "cmeel.prefix" in fallback, fallback


def test_configure_falls_back_to_the_pybind11_of_the_building_python(tmp_path):
    """pybind11 >= 2.12 comes from PyPI (Debian 12's is 2.10): found through pybind11.get_cmake_dir()."""
    import pybind11

    proc = configure(tmp_path / "py", "-DSERVOLOOP_BUILD_PYTHON=ON")
    assert proc.returncode == 0, proc.stderr
    pybind11_dir = re.search(r"^pybind11_DIR:PATH=(.*)$", (tmp_path / "py" / "CMakeCache.txt").read_text(), re.M).group(1)
    if Path(pybind11_dir).resolve() != Path(pybind11.get_cmake_dir()).resolve():
        pytest.skip(f"pybind11 found elsewhere first ({pybind11_dir})")
    assert "pybind11: from the PyPI package pybind11" in proc.stdout, proc.stdout
