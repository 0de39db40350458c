# servoloop_eigen_checks(target): Eigen's allocation check and live assertions for every
# translation unit of target (cpp/src/core/eigen_checks.hpp says what and why). Per target, never
# per file: two translation units that saw different Eigen configurations would link two
# different definitions of the same inline Eigen functions.
function(servoloop_eigen_checks target)
  target_compile_definitions(${target} PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  target_compile_options(${target} PRIVATE "SHELL:-include \"${PROJECT_SOURCE_DIR}/cpp/src/core/eigen_checks.hpp\"")
endfunction()
