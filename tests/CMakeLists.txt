include(GoogleTest)
add_library(flexid_test_support INTERFACE)
target_include_directories(flexid_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(flexid_test_support INTERFACE Eigen3::Eigen GTest::gtest)
target_compile_definitions(flexid_test_support INTERFACE
  FLEXID_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FLEXID_BINARY="$<TARGET_FILE:flexid>")

# The malloc interposition of flexid_test/allocation_counter.hpp, linked only by the binaries
# that count allocations (test_rig, test_ident).
add_library(flexid_test_allocation_counter STATIC ${CMAKE_CURRENT_SOURCE_DIR}/support/allocation_counter.cpp)
target_link_libraries(flexid_test_allocation_counter PUBLIC flexid_test_support)

# tests/ mirrors the source folders: one GoogleTest binary per folder.
foreach(folder model datasets ident control rig studies report live cli)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(sources)
    add_subdirectory(${folder})
  endif()
endforeach()

# Ten minutes of libFuzzer per parser (issues 14 and 15), clang-built in build-fuzz:
# `ctest -L fuzz`; never in CI (scripts/test.sh excludes the label). RUN_SERIAL: each fuzzer
# wants a core, and they share build-fuzz.
foreach(target rig_protocol rig_key_file log_import model_file documents scenario_file
    campaign_rows excitation_spec live_protocol)
  add_test(NAME fuzz_${target}_10_minutes COMMAND ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh ${target} 600)
  set_tests_properties(fuzz_${target}_10_minutes PROPERTIES LABELS fuzz TIMEOUT 1500 RUN_SERIAL ON)
endforeach()

# The CMake package (issue 18): install into a scratch prefix, build an out-of-tree project with
# find_package(flexid), run it. Needs the whole build (it installs the flexid executable too).
add_test(NAME Package.InstalledFlexidServesAnOutOfTreeFindPackageConsumer
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${PROJECT_BINARY_DIR}/package-test -P ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer_test.cmake)
set_tests_properties(Package.InstalledFlexidServesAnOutOfTreeFindPackageConsumer PROPERTIES TIMEOUT 300
  LABELS package)

# Every tracked C++ source follows .clang-format (clang-format 14; scripts/format-check.sh --fix).
add_test(NAME Format.EveryTrackedSourceFollowsClangFormat
  COMMAND ${PROJECT_SOURCE_DIR}/scripts/format-check.sh)
set_tests_properties(Format.EveryTrackedSourceFollowsClangFormat PROPERTIES LABELS format)

# The Python module (docs/python.md): the pytest suite in tests/python, one ctest per file, on the
# package assembled in the build tree, and the example script docs/examples/pipeline.py. Each
# Python function is checked against the flexid executable's result on the same data.
if(FLEXID_PYTHON)
  set(python_test_env
    PYTHONPATH=${PROJECT_BINARY_DIR}/python
    FLEXID_BINARY=$<TARGET_FILE:flexid>
    FLEXID_SOURCE_DIR=${PROJECT_SOURCE_DIR}
    PYTHONDONTWRITEBYTECODE=1)
  file(GLOB python_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  foreach(test_file ${python_tests})
    get_filename_component(test_name ${test_file} NAME_WE)
    add_test(NAME Python.${test_name}
      COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test_file}
      WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
    set_tests_properties(Python.${test_name} PROPERTIES LABELS python TIMEOUT 600
      ENVIRONMENT "${python_test_env}")
  endforeach()
  add_test(NAME Python.ExamplePipelineScriptRuns
    COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/docs/examples/pipeline.py
      --out ${PROJECT_BINARY_DIR}/python-example
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties(Python.ExamplePipelineScriptRuns PROPERTIES LABELS python TIMEOUT 600
    ENVIRONMENT "${python_test_env}")
endif()
if(FLEXID_PYTHON)
  add_test(NAME Python.InstalledPackageImportsFromSitePackages
    COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
      -DWORK_DIR=${PROJECT_BINARY_DIR}/python-install-test -DPYTHON=${Python3_EXECUTABLE}
      -DSITE_DIR=${FLEXID_PYTHON_INSTALL_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/python/installed_test.cmake)
  set_tests_properties(Python.InstalledPackageImportsFromSitePackages PROPERTIES LABELS python
    TIMEOUT 300)
endif()
