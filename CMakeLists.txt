cmake_minimum_required(VERSION 3.22)
project(servoloop VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Deterministic control of CAN-driven robot joints")

option(SERVOLOOP_BUILD_TESTS "Build the C++ unit tests (GoogleTest, ctest)" ON)
option(SERVOLOOP_BUILD_PYTHON "Build the Python extension servoloop._core" OFF)
option(SERVOLOOP_BUILD_APPS "Build servoloopd and servoloop-sim" ON)
option(SERVOLOOP_BUILD_BENCH "Build the benchmarks in tools/bench" OFF)
option(SERVOLOOP_WERROR "Treat compiler warnings as errors (CI)" OFF)
set(SERVOLOOP_SANITIZE "" CACHE STRING "Sanitizers: '', 'address,undefined' or 'thread'")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

include(GNUInstallDirs)
include(cmake/Dependencies.cmake)
include(cmake/Warnings.cmake)
include(cmake/EigenChecks.cmake)

# --- the library: one static library per area (cpp/src/<area>/*.cpp), so that an area builds
# and tests on its own; servoloop::servoloop is all of them except the daemon assembly.
include(cmake/Areas.cmake)
servoloop_area(core)
servoloop_area(can DEPS core)
servoloop_area(control DEPS core)
servoloop_area(lti DEPS core)
servoloop_eigen_checks(servoloop_lti)
if(SERVOLOOP_SANITIZE)
  # Sanitizer jobs reach the lti code only through the daemon's tests (the lti tests themselves
  # are long there): at -O0 its Eigen-heavy design code compiles in a fraction of the -O1 time.
  target_compile_options(servoloop_lti PRIVATE -O0)
endif()
servoloop_area(dynamics DEPS control core)
# URDF parsing (cmake/Dependencies.cmake); PRIVATE, but a static library exports it as link-only.
target_link_libraries(servoloop_dynamics PRIVATE tinyxml2::tinyxml2)
servoloop_area(drivers DEPS can core)
servoloop_area(sim DEPS dynamics drivers can core)
servoloop_area(rt DEPS drivers control can core)
add_library(servoloop INTERFACE)
add_library(servoloop::servoloop ALIAS servoloop)
target_link_libraries(servoloop INTERFACE ${SERVOLOOP_AREAS})

# --- daemon assembly (config, control socket, telemetry): apps and bindings ---------------
servoloop_area(daemon DEPS rt sim drivers dynamics control lti can core)
# toml++ header-only: the wheel and the executables then need no libtomlplusplus.so at run time.
get_target_property(SERVOLOOP_TOML_INCLUDE tomlplusplus::tomlplusplus INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(servoloop_daemon SYSTEM PRIVATE ${SERVOLOOP_TOML_INCLUDE})
target_compile_definitions(servoloop_daemon PRIVATE TOML_HEADER_ONLY=1)
target_link_libraries(servoloop_daemon PRIVATE nlohmann_json::nlohmann_json)

if(SERVOLOOP_BUILD_APPS)
  add_executable(servoloopd cpp/apps/servoloopd/main.cpp)
  target_link_libraries(servoloopd PRIVATE servoloop_daemon)
  add_executable(servoloop-sim cpp/apps/servoloop-sim/main.cpp)
  target_link_libraries(servoloop-sim PRIVATE servoloop_sim)
  foreach(app servoloopd servoloop-sim)
    servoloop_warnings(${app})
    # `--version` prints the project's version, the one pyproject.toml reads from this file too.
    target_compile_definitions(${app} PRIVATE SERVOLOOP_VERSION="${PROJECT_VERSION}")
  endforeach()
endif()

if(SERVOLOOP_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

if(SERVOLOOP_BUILD_BENCH)
  add_subdirectory(tools/bench)
endif()

if(SERVOLOOP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

include(cmake/Install.cmake)
