# libFuzzer target for the rig packet decoders (rig/protocol.hpp). Clang only:
#   CXX=clang++ cmake -S . -B build-fuzz -DFLEXID_FUZZ=ON && cmake --build build-fuzz --target fuzz_rig_protocol
#   build-fuzz/fuzz/fuzz_rig_protocol -max_total_time=60
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FLEXID_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
endif()
# Only the protocol source: the decoder has no dependencies, so the target builds in seconds.
add_executable(fuzz_rig_protocol fuzz_rig_protocol.cpp ${PROJECT_SOURCE_DIR}/rig/src/protocol.cpp)
target_include_directories(fuzz_rig_protocol PRIVATE ${PROJECT_SOURCE_DIR}/rig/include)
target_compile_options(fuzz_rig_protocol PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_rig_protocol PRIVATE -fsanitize=fuzzer,address,undefined)
