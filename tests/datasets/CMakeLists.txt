file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_datasets SOURCES ${sources} DEPS flexid::datasets nlohmann_json::nlohmann_json
  flexid::zstd flexid::zlib)
