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
configure_package_config_file(cmake/servoloopConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/servoloopConfig.cmake INSTALL_DESTINATION ${SERVOLOOP_CMAKE_DIR})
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
  # The daemon's systemd unit and sysusers file go to <prefix>/share/servoloop/systemd; from a wheel
  # that prefix is the environment's (sys.prefix), as bin/ is for the executables (docs/deploy.md).
  if(DEFINED SKBUILD_DATA_DIR)
    install(DIRECTORY share/systemd DESTINATION ${SKBUILD_DATA_DIR}/${CMAKE_INSTALL_DATADIR}/servoloop COMPONENT apps)
  else()
    install(DIRECTORY share/systemd DESTINATION ${CMAKE_INSTALL_DATADIR}/servoloop COMPONENT apps)
  endif()
endif()
