file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_rig SOURCES ${sources} DEPS flexid::rig flexid_test_allocation_counter)
