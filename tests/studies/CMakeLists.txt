file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_studies SOURCES ${sources} DEPS flexid::studies)
target_include_directories(test_studies PRIVATE ${PROJECT_SOURCE_DIR}/tests/rig)
