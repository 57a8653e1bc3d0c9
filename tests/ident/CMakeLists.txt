file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_ident SOURCES ${sources} DEPS flexid::ident)
