# Unit tests of the report library (the end-to-end `flexid report` tests are in tests/cli).
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_report SOURCES ${sources} DEPS flexid::report flexid::datasets
  nlohmann_json::nlohmann_json)
