# A C++ project using an installed servoloop: configure with -DCMAKE_PREFIX_PATH=<install prefix>.
cmake_minimum_required(VERSION 3.22)
project(servoloop_consumer LANGUAGES CXX)
find_package(servoloop 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE servoloop::servoloop)
