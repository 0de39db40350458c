# servoloop_area(NAME [DEPS area...]): target servoloop_NAME from cpp/src/NAME/*.cpp (a static
# library, or an interface library while the area is header-only), linked to the areas it uses.
# DEPS are exactly the areas whose headers the area includes: the ctest test area_deps
# (cmake/check_area_deps.cmake) fails otherwise, so the declared graph is the real one.
set(SERVOLOOP_AREAS "")
set_property(GLOBAL PROPERTY SERVOLOOP_AREA_DECLARATIONS "")
function(servoloop_area name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cpp/src/${name}/*.cpp)
  set(target servoloop_${name})
  # name:dep,dep,... for the dependency check; '|' and ',' survive add_test's argument lists.
  string(REPLACE ";" "," dep_list "${ARG_DEPS}")
  set_property(GLOBAL APPEND_STRING PROPERTY SERVOLOOP_AREA_DECLARATIONS "|${name}:${dep_list}")
  set(deps "")
  foreach(dep ${ARG_DEPS})
    list(APPEND deps servoloop_${dep})
  endforeach()
  if(sources)
    add_library(${target} STATIC ${sources})
    target_include_directories(${target} PUBLIC
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include>
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/src>
      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_link_libraries(${target} PUBLIC ${deps} Eigen3::Eigen Threads::Threads)
    target_compile_features(${target} PUBLIC cxx_std_20)
    servoloop_warnings(${target})
  else()
    add_library(${target} INTERFACE)
    target_include_directories(${target} INTERFACE
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include>
      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_link_libraries(${target} INTERFACE ${deps} Eigen3::Eigen Threads::Threads)
    target_compile_features(${target} INTERFACE cxx_std_20)
  endif()
  add_library(servoloop::${name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  if(NOT name STREQUAL "daemon")
    set(SERVOLOOP_AREAS ${SERVOLOOP_AREAS} ${target} PARENT_SCOPE)
  endif()
endfunction()
