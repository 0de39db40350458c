# The extension module servoloop._core: one bind_<area>.cpp per area, thin wrappers only.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.12 CONFIG REQUIRED)
file(GLOB SERVOLOOP_BIND_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
pybind11_add_module(_core ${SERVOLOOP_BIND_SOURCES})
target_link_libraries(_core PRIVATE servoloop_daemon servoloop)
install(TARGETS _core LIBRARY DESTINATION servoloop COMPONENT python)
target_compile_definitions(_core PRIVATE SERVOLOOP_VERSION="${PROJECT_VERSION}")
