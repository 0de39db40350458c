# One GoogleTest binary per area keeps rebuilds small; ctest discovers every TEST().
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(servoloop_test_support OBJECT support/alloc_counter.cpp)
target_include_directories(servoloop_test_support PUBLIC support)
target_link_libraries(servoloop_test_support PUBLIC servoloop_core GTest::gtest)
# eigen_assert that counts (for test binaries built with servoloop_eigen_checks but no lti).
add_library(servoloop_test_eigen_counter OBJECT support/eigen_assert_counter.cpp)
target_include_directories(servoloop_test_eigen_counter PUBLIC support)
servoloop_warnings(servoloop_test_eigen_counter)

file(GLOB SERVOLOOP_TEST_AREAS LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(area_dir ${SERVOLOOP_TEST_AREAS})
  if(IS_DIRECTORY ${area_dir})
    get_filename_component(area ${area_dir} NAME)
    if(area STREQUAL "support")
      continue()
    endif()
    file(GLOB area_sources CONFIGURE_DEPENDS ${area_dir}/*.cpp)
    if(area_sources)
      add_executable(test_${area} ${area_sources})
      # tests/cpp/system/ tests several areas together: it links the whole assembly.
      set(area_lib servoloop_${area})
      if(NOT TARGET ${area_lib})
        set(area_lib servoloop_daemon servoloop)
      endif()
      target_link_libraries(test_${area} PRIVATE ${area_lib} servoloop_test_support GTest::gtest_main
                            nlohmann_json::nlohmann_json)
      target_compile_definitions(test_${area} PRIVATE SERVOLOOP_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data")
      servoloop_warnings(test_${area})
      # Eigen's allocation check and live assertions, for the whole binary (cmake/EigenChecks.cmake):
      # lti as its library is built (a failed assertion aborts), control and dynamics for their
      # allocation tests (*_alloc.cpp), where a failed assertion is counted.
      if(area STREQUAL "lti")
        servoloop_eigen_checks(test_${area})
      elseif(area STREQUAL "control" OR area STREQUAL "dynamics")
        servoloop_eigen_checks(test_${area})
        target_link_libraries(test_${area} PRIVATE servoloop_test_eigen_counter)
      endif()
      gtest_discover_tests(test_${area} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "cpp;${area}")
    endif()
  endif()
endforeach()

# The daemon's tests read TOML tables with the validator's own reader (header-only toml++, as
# the daemon library compiles it), and run the daemon against the simulator's drives.
if(TARGET test_daemon)
  target_include_directories(test_daemon SYSTEM PRIVATE ${SERVOLOOP_TOML_INCLUDE})
  target_compile_definitions(test_daemon PRIVATE TOML_HEADER_ONLY=1)
  target_link_libraries(test_daemon PRIVATE servoloop_sim)
endif()

# The areas' declared DEPS are the areas they include, no more, no fewer (cmake/Areas.cmake).
get_property(SERVOLOOP_AREA_DECLARATIONS GLOBAL PROPERTY SERVOLOOP_AREA_DECLARATIONS)
add_test(NAME area_deps
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DAREAS=${SERVOLOOP_AREA_DECLARATIONS}
                 -P ${PROJECT_SOURCE_DIR}/cmake/check_area_deps.cmake)
set_tests_properties(area_deps PROPERTIES LABELS "cpp")
