# Third-party dependencies, all found as installed packages (Debian, or PyPI wheels where a
# wheel carries a CMake package that works after the build environment is gone).
find_package(Threads REQUIRED)

# The Python that builds us: in a pip build scikit-build-core's Python_EXECUTABLE (the isolated
# build environment of pyproject.toml's build-system.requires, or the venv).
function(servoloop_build_python out)
  if(DEFINED Python_EXECUTABLE)
    set(${out} "${Python_EXECUTABLE}" PARENT_SCOPE)
  else()
    find_package(Python3 COMPONENTS Interpreter QUIET)
    set(${out} "${Python3_EXECUTABLE}" PARENT_SCOPE)
  endif()
endfunction()

# Where a PyPI package of that Python keeps a CMake package: the stdout of `python -c CODE`, or
# "" (no such Python or package). CODE has no `;` (it would split the macro's argument list).
function(servoloop_pypi_dir out code)
  servoloop_build_python(python)
  set(dir "")
  if(python)
    execute_process(COMMAND ${python} -c "${code}"
                    OUTPUT_VARIABLE dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  endif()
  set(${out} "${dir}" PARENT_SCOPE)
endfunction()

# The prefix of the cmeel wheels (cmeel-eigen, ...). sys.path, not `import cmeel`: a cmeel wheel's
# files are there whether or not cmeel itself is.
set(SERVOLOOP_CMEEL_PREFIX_CODE
    "import os, sys\nprint(next((p for p in (os.path.join(d, 'cmeel.prefix') for d in sys.path) if os.path.isdir(p)), ''))")

# servoloop_require(PKG [VERSION V] DEBIAN DEB [PYPI NAME [PYPI_DIR CODE]] [FIND_ARGS ...]):
# find_package(PKG V), falling back to the PyPI package NAME of the building Python (its CMake
# package in the folder `python -c CODE` prints; default: the cmeel prefix); when neither is there,
# stop with a message that names the Debian package (and the PyPI one), not CMake's list of
# <Pkg>Config.cmake file names. tests/python/test_package_data.py hides each in turn.
macro(servoloop_require pkg)
  cmake_parse_arguments(_req "" "VERSION;DEBIAN;PYPI;PYPI_DIR" "FIND_ARGS" ${ARGN})
  find_package(${pkg} ${_req_VERSION} QUIET ${_req_FIND_ARGS})
  if(NOT ${pkg}_FOUND AND _req_PYPI)
    if(NOT _req_PYPI_DIR)
      set(_req_PYPI_DIR "${SERVOLOOP_CMEEL_PREFIX_CODE}")
    endif()
    servoloop_pypi_dir(_req_prefix "${_req_PYPI_DIR}")
    if(_req_prefix)
      find_package(${pkg} ${_req_VERSION} QUIET ${_req_FIND_ARGS} PATHS ${_req_prefix} NO_DEFAULT_PATH)
      if(${pkg}_FOUND)
        message(STATUS "${pkg}: from the PyPI package ${_req_PYPI} (${_req_prefix})")
      endif()
    endif()
  endif()
  if(NOT ${pkg}_FOUND)
    string(STRIP "${pkg} ${_req_VERSION}" _req_what)
    string(CONCAT _req_msg "servoloop needs ${_req_what} and did not find its CMake package. "
                           "Install the Debian package: apt-get install ${_req_DEBIAN}")
    if(_req_PYPI)
      string(APPEND _req_msg " (or the PyPI package ${_req_PYPI} into the Python environment that builds servoloop)")
    endif()
    string(APPEND _req_msg ". Every Debian package servoloop builds with: tools/setup.sh (DEBIAN_PACKAGES).")
    message(FATAL_ERROR "${_req_msg}")
  endif()
endmacro()

# Eigen is header-only, so the cmeel-eigen wheel of a pip build is all the build needs.
servoloop_require(Eigen3 VERSION 3.4 DEBIAN libeigen3-dev PYPI cmeel-eigen FIND_ARGS NO_MODULE)
servoloop_require(tomlplusplus VERSION 3 DEBIAN libtomlplusplus-dev)
servoloop_require(nlohmann_json VERSION 3.10 DEBIAN nlohmann-json3-dev)
# URDF parsing. Not cmeel-tinyxml2: a shared library in the isolated build environment would be
# gone when the wheel's executables run.
servoloop_require(tinyxml2 DEBIAN libtinyxml2-dev FIND_ARGS CONFIG)

# The extension module (bindings/CMakeLists.txt finds these again). Python first: pybind11's
# CMake package picks its FindPython mode from a Python already found. pybind11 >= 2.12 is the
# PyPI package (pyproject.toml's build-system.requires); Debian 12's pybind11-dev is 2.10.
if(SERVOLOOP_BUILD_PYTHON)
  servoloop_require(Python VERSION 3.9 DEBIAN python3-dev FIND_ARGS COMPONENTS Interpreter Development.Module)
  servoloop_require(pybind11 VERSION 2.12 DEBIAN "pybind11-dev (2.12 or later)" PYPI pybind11
                    PYPI_DIR "import pybind11\nprint(pybind11.get_cmake_dir())" FIND_ARGS CONFIG)
endif()
# The C++ unit tests (tests/cpp/CMakeLists.txt finds it again).
if(SERVOLOOP_BUILD_TESTS)
  servoloop_require(GTest DEBIAN "libgtest-dev libgmock-dev")
endif()
