# Benchmarks (not run by the tests): tools/bench/bench_*.py drive these and print the figures
# quoted in docs/. Build with -DSERVOLOOP_BUILD_BENCH=ON.
foreach(name pid lti)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench_${name}.cpp)
    add_executable(bench_${name} bench_${name}.cpp)
    target_link_libraries(bench_${name} PRIVATE servoloop)
  endif()
endforeach()
