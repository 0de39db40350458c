# Third-party dependencies, all found as installed packages (Debian or PyPI wheels).
find_package(Threads REQUIRED)

# Eigen 3.4: Debian's libeigen3-dev, or the cmeel-eigen wheel for a pip-only build.
find_package(Eigen3 3.4 QUIET NO_MODULE)
if(NOT Eigen3_FOUND)
  find_package(Python3 COMPONENTS Interpreter QUIET)
  if(Python3_FOUND)
    execute_process(COMMAND ${Python3_EXECUTABLE} -c "import cmeel, sys; sys.stdout.write(cmeel.cmeel_prefix() if hasattr(cmeel,'cmeel_prefix') else '')"
                    OUTPUT_VARIABLE _cmeel_prefix ERROR_QUIET)
    if(_cmeel_prefix)
      list(APPEND CMAKE_PREFIX_PATH "${_cmeel_prefix}")
    endif()
  endif()
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
endif()

find_package(tomlplusplus 3 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
