# libFuzzer target for the rig packet decoders (rig/protocol.hpp). Clang only:
#   CXX=clang++ cmake -S . -B build-fuzz -DFLEXID_FUZZ=ON && cmake --build build-fuzz --target fuzz_rig_protocol
#   build-fuzz/fuzz/fuzz_rig_protocol -max_total_time=60
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FLEXID_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
endif()
# Only the protocol source (and libsodium, uninstrumented, for its HMAC): the target builds in
# seconds. Both protocol versions; v2 datagrams also "signed" with a test key.
add_executable(fuzz_rig_protocol fuzz_rig_protocol.cpp ${PROJECT_SOURCE_DIR}/rig/src/protocol.cpp)
target_include_directories(fuzz_rig_protocol PRIVATE ${PROJECT_SOURCE_DIR}/rig/include)
target_link_libraries(fuzz_rig_protocol PRIVATE flexid::sodium)
target_compile_options(fuzz_rig_protocol PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_rig_protocol PRIVATE -fsanitize=fuzzer,address,undefined)

# libFuzzer target for the rig key-file parser (rig/key_file.hpp):
#   build-fuzz/fuzz/fuzz_rig_key_file -max_total_time=60
# The parser and the protocol are instrumented; the datasets library (the key file's writer)
# is linked as it is.
add_executable(fuzz_rig_key_file fuzz_rig_key_file.cpp ${PROJECT_SOURCE_DIR}/rig/src/key_file.cpp
  ${PROJECT_SOURCE_DIR}/rig/src/protocol.cpp)
target_include_directories(fuzz_rig_key_file PRIVATE ${PROJECT_SOURCE_DIR}/rig/include)
target_link_libraries(fuzz_rig_key_file PRIVATE flexid::datasets flexid::sodium)
target_compile_options(fuzz_rig_key_file PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_rig_key_file PRIVATE -fsanitize=fuzzer,address,undefined)

# libFuzzer target for the log readers (datasets/log_import.hpp: files from other tools and
# flexid logs):
#   cmake --build build-fuzz --target fuzz_log_import
#   build-fuzz/fuzz/fuzz_log_import -max_total_time=60 -timeout=10
# The datasets sources are compiled in (instrumented); the model library they use is linked.
file(GLOB fuzz_log_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/datasets/src/*.cpp)
add_executable(fuzz_log_import fuzz_log_import.cpp ${fuzz_log_sources})
target_include_directories(fuzz_log_import PRIVATE ${PROJECT_SOURCE_DIR}/datasets/include)
target_link_libraries(fuzz_log_import PRIVATE flexid::model Eigen3::Eigen flexid::opencv_core
  flexid::sodium flexid::libyaml)
target_compile_options(fuzz_log_import PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_log_import PRIVATE -fsanitize=fuzzer,address,undefined)

# libFuzzer target for the model file reader (datasets/model_file.hpp), same sources:
#   cmake --build build-fuzz --target fuzz_model_file
#   build-fuzz/fuzz/fuzz_model_file -max_total_time=60 -timeout=10
add_executable(fuzz_model_file fuzz_model_file.cpp ${fuzz_log_sources})
target_include_directories(fuzz_model_file PRIVATE ${PROJECT_SOURCE_DIR}/datasets/include)
target_link_libraries(fuzz_model_file PRIVATE flexid::model Eigen3::Eigen flexid::opencv_core
  flexid::sodium flexid::libyaml)
target_compile_options(fuzz_model_file PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_model_file PRIVATE -fsanitize=fuzzer,address,undefined)

# libFuzzer target for the excitation spec parser (datasets/excitation.hpp), same sources:
#   cmake --build build-fuzz --target fuzz_excitation_spec
#   build-fuzz/fuzz/fuzz_excitation_spec -max_total_time=60 -timeout=10
add_executable(fuzz_excitation_spec fuzz_excitation_spec.cpp ${fuzz_log_sources})
target_include_directories(fuzz_excitation_spec PRIVATE ${PROJECT_SOURCE_DIR}/datasets/include)
target_link_libraries(fuzz_excitation_spec PRIVATE flexid::model Eigen3::Eigen
  flexid::opencv_core flexid::sodium flexid::libyaml)
target_compile_options(fuzz_excitation_spec PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_excitation_spec PRIVATE -fsanitize=fuzzer,address,undefined)

# libFuzzer target for the parameter, controller and sidecar loaders (one YAML reader under
# all of them); datasets and control compiled in (instrumented):
#   cmake --build build-fuzz --target fuzz_documents
#   build-fuzz/fuzz/fuzz_documents -max_total_time=60 -timeout=10
file(GLOB fuzz_control_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/control/src/*.cpp)
add_executable(fuzz_documents fuzz_documents.cpp ${fuzz_log_sources} ${fuzz_control_sources})
target_include_directories(fuzz_documents PRIVATE ${PROJECT_SOURCE_DIR}/datasets/include
  ${PROJECT_SOURCE_DIR}/control/include)
target_link_libraries(fuzz_documents PRIVATE flexid::model Eigen3::Eigen flexid::opencv_core
  flexid::sodium flexid::libyaml)
target_compile_options(fuzz_documents PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_documents PRIVATE -fsanitize=fuzzer,address,undefined)

# libFuzzer target for scenario files: studies/src/scenario_file.cpp instrumented, the rest of flexid
# linked as built (the instrumented object's symbols take precedence over the archive's):
#   build-fuzz/fuzz/fuzz_scenario_file -max_total_time=60 -timeout=10
add_executable(fuzz_scenario_file fuzz_scenario_file.cpp
  ${PROJECT_SOURCE_DIR}/studies/src/scenario_file.cpp)
target_link_libraries(fuzz_scenario_file PRIVATE flexid::studies)
target_compile_options(fuzz_scenario_file PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_scenario_file PRIVATE -fsanitize=fuzzer,address,undefined)

# libFuzzer target for campaign row files (summary.csv, journals): studies/src/campaign_state.cpp
# instrumented, the rest of flexid linked as built:
#   build-fuzz/fuzz/fuzz_campaign_rows -max_total_time=60 -timeout=10
add_executable(fuzz_campaign_rows fuzz_campaign_rows.cpp
  ${PROJECT_SOURCE_DIR}/studies/src/campaign_state.cpp)
target_link_libraries(fuzz_campaign_rows PRIVATE flexid::studies)
target_compile_options(fuzz_campaign_rows PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_campaign_rows PRIVATE -fsanitize=fuzzer,address,undefined)

# libFuzzer target for the live view's client requests (live/protocol.hpp): the parser
# instrumented, nlohmann's JSON header-only:
#   build-fuzz/fuzz/fuzz_live_protocol -max_total_time=60 -timeout=10
add_executable(fuzz_live_protocol fuzz_live_protocol.cpp ${PROJECT_SOURCE_DIR}/live/src/protocol.cpp
  ${PROJECT_SOURCE_DIR}/datasets/src/json_text.cpp)
target_include_directories(fuzz_live_protocol PRIVATE ${PROJECT_SOURCE_DIR}/live/include
  ${PROJECT_SOURCE_DIR}/datasets/include)
target_link_libraries(fuzz_live_protocol PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(fuzz_live_protocol PRIVATE -fsanitize=fuzzer,address,undefined -g)
target_link_options(fuzz_live_protocol PRIVATE -fsanitize=fuzzer,address,undefined)
