# End-to-end tests that run the flexid executable.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_cli SOURCES ${sources} DEPS flexid::datasets flexid::model TIMEOUT 300)
add_dependencies(test_cli flexid)
