# Installed CMake package: find_package(servoloop) + target servoloop::servoloop.
include(CMakePackageConfigHelpers)
# Component "dev" is the C++ SDK (libraries, headers, CMake config): `cmake --install BUILD
# --component dev --prefix P` installs just that, also from the tree pip builds.
install(TARGETS servoloop ${SERVOLOOP_AREAS} EXPORT servoloopTargets COMPONENT dev
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY cpp/include/servoloop DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
set(SERVOLOOP_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/servoloop)
install(EXPORT servoloopTargets NAMESPACE servoloop:: DESTINATION ${SERVOLOOP_CMAKE_DIR} COMPONENT dev)
set(SERVOLOOP_INSTALL_DATA_DIR ${CMAKE_INSTALL_DATADIR}/servoloop)
configure_package_config_file(cmake/servoloopConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/servoloopConfig.cmake INSTALL_DESTINATION ${SERVOLOOP_CMAKE_DIR}
  PATH_VARS SERVOLOOP_INSTALL_DATA_DIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/servoloopConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/servoloopConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/servoloopConfigVersion.cmake
        DESTINATION ${SERVOLOOP_CMAKE_DIR} COMPONENT dev)
if(SERVOLOOP_BUILD_APPS)
  # In a wheel (scikit-build-core) the executables go to the environment's bin/ like scripts.
  if(DEFINED SKBUILD_SCRIPTS_DIR)
    install(TARGETS servoloopd servoloop-sim RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT apps)
  else()
    install(TARGETS servoloopd servoloop-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT apps)
  endif()
endif()

# The data files (share/: the ODrive DBC, the simulated drive's EDS, servoloopd's systemd unit):
# <prefix>/share/servoloop for the SDK and the executables, where the package config's
# servoloop_DATA_DIR points, and inside the Python package (servoloop/share) in a wheel, where
# importlib.resources finds them (servoloop.resources).
set(SERVOLOOP_DATA_DIRS share/dbc share/eds share/systemd)
set(data_components dev)
if(SERVOLOOP_BUILD_APPS AND NOT DEFINED SKBUILD)  # in a wheel the package carries them
  list(APPEND data_components apps)
endif()
foreach(component ${data_components})
  install(DIRECTORY ${SERVOLOOP_DATA_DIRS} DESTINATION ${SERVOLOOP_INSTALL_DATA_DIR} COMPONENT ${component})
endforeach()
if(SERVOLOOP_BUILD_PYTHON)
  install(DIRECTORY ${SERVOLOOP_DATA_DIRS} DESTINATION servoloop/share COMPONENT python)
endif()
