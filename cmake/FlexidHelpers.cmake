# flexid_add_library(NAME SOURCES ... DEPS ...) creates flexid_NAME with alias flexid::NAME,
# public headers in NAME/include; installed and exported as flexid::NAME (flexidConfig.cmake).
function(flexid_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(flexid_${name} ${ARG_SOURCES})
  target_include_directories(flexid_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(flexid_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(flexid_${name} PROPERTIES EXPORT_NAME ${name})
  add_library(flexid::${name} ALIAS flexid_${name})
  install(TARGETS flexid_${name} EXPORT flexidTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()

# flexid_add_test(NAME SOURCES ... DEPS ... [LABELS ...]) registers one GoogleTest binary; every
# TEST in it becomes a ctest test.
# LOCKED FILTER LOCK: the tests matching the gtest filter FILTER take the ctest RESOURCE_LOCK
# LOCK, so that no two of them run at once under ctest -j (the live-view tests each run a paced
# rig and a browser, and count what arrives in a window of time).
function(flexid_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS;LOCKED" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} flexid_test_support GTest::gtest GTest::gtest_main)
  # Test code only sets up data and checks results (the libraries it calls keep the Release
  # flags), so it is built at -O1 with a precompiled Eigen + GoogleTest header: this keeps the
  # fresh-machine build of the suite within its time budget.
  if(CMAKE_BUILD_TYPE STREQUAL "Release" AND NOT FLEXID_SANITIZERS)
    target_compile_options(${name} PRIVATE -O1)
  endif()
  target_precompile_headers(${name} PRIVATE <Eigen/Dense> <gtest/gtest.h>)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  if(ARG_LOCKED)
    list(GET ARG_LOCKED 0 locked_filter)
    list(GET ARG_LOCKED 1 lock)
    gtest_discover_tests(${name}
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
      TEST_FILTER "-${locked_filter}"
      PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}"
      DISCOVERY_TIMEOUT 60)
    gtest_discover_tests(${name}
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
      TEST_FILTER "${locked_filter}"
      # LABELS last: an empty value would shift the pairs after it.
      PROPERTIES TIMEOUT ${ARG_TIMEOUT} RESOURCE_LOCK ${lock} LABELS "${ARG_LABELS}"
      DISCOVERY_TIMEOUT 60)
  else()
    gtest_discover_tests(${name}
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
      PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}"
      DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

# flexid_add_benchmark(NAME SOURCES ... DEPS ...)
function(flexid_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
endfunction()
