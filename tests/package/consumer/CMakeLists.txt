# A project outside the flexid tree that uses an installed flexid through find_package, as a
# lab's own tool would (tests/package/consumer_test.cmake builds and runs it).
cmake_minimum_required(VERSION 3.22)
project(flexid_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(flexid 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE flexid::model flexid::datasets flexid::ident flexid::control
  flexid::rig flexid::studies flexid::report)
target_compile_definitions(consumer PRIVATE CONSUMER_DATA_DIR="${flexid_DATA_DIR}")
