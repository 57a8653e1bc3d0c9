file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_ident SOURCES ${sources} DEPS flexid::ident flexid_test_allocation_counter)
# Long runs (not in CI): ctest -L soak.
flexid_add_test(test_ident_soak SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/rls_soak.cpp
  DEPS flexid::ident LABELS soak TIMEOUT 1800)
# pem_kernels_test.cpp checks ident's internal kernels (ident/src/pem_internal.hpp) directly.
target_include_directories(test_ident PRIVATE ${PROJECT_SOURCE_DIR}/ident/src)
