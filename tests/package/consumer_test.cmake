# ctest -R Package: installs this build tree into a scratch prefix, builds tests/package/consumer
# against it with find_package(flexid), runs it, and checks that the installed executable
# reports its version and finds the shipped data beside itself (not in the source tree).
# Arguments: -DBUILD_DIR= -DSOURCE_DIR= -DWORK_DIR=
cmake_minimum_required(VERSION 3.22)
file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

function(run_step what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(step_output "${out}${err}" PARENT_SCOPE)
endfunction()

run_step("cmake --install" ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(f lib/cmake/flexid/flexidConfig.cmake lib/cmake/flexid/flexidConfigVersion.cmake
    include/flexid/version.hpp include/flexid/ident/pem.hpp bin/flexid
    share/flexid/datasets/ist-prbs.csv share/flexid/datasets/ist-prbs.yaml
    share/flexid/scenarios/seed-validation.yaml
    share/bash-completion/completions/flexid share/zsh/vendor-completions/_flexid
    share/man/man1/flexid.1)
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "the install has no ${f}")
  endif()
endforeach()
if(EXISTS "${prefix}/share/flexid/datasets/CMakeLists.txt" OR EXISTS "${prefix}/share/flexid/datasets/src")
  message(FATAL_ERROR "the install copied the datasets library's sources into share/flexid")
endif()

run_step("configuring the consumer" ${CMAKE_COMMAND} -S "${SOURCE_DIR}/tests/package/consumer"
  -B "${WORK_DIR}/consumer-build" -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=Release)
run_step("building the consumer" ${CMAKE_COMMAND} --build "${WORK_DIR}/consumer-build")
run_step("running the consumer" "${WORK_DIR}/consumer-build/consumer")
message(STATUS "${step_output}")

run_step("flexid --version" "${prefix}/bin/flexid" --version)
if(NOT step_output MATCHES "^flexid [0-9]+\\.[0-9]+\\.[0-9]+ \\(")
  message(FATAL_ERROR "flexid --version printed '${step_output}', expected 'flexid X.Y.Z (REVISION)'")
endif()

# The installed completion script is the one the installed binary generates (not a stale copy).
run_step("flexid completion bash" "${prefix}/bin/flexid" completion bash)
file(READ "${prefix}/share/bash-completion/completions/flexid" installed_completion)
if(NOT installed_completion STREQUAL step_output)
  message(FATAL_ERROR "the installed bash completion differs from `flexid completion bash`")
endif()

# The installed pipeline takes its default data from PREFIX/share/flexid: with one shipped log
# removed there (and the source tree intact) it must name the installed path.
file(REMOVE "${prefix}/share/flexid/datasets/ist-prbs.csv")
execute_process(COMMAND "${prefix}/bin/flexid" pipeline --out "${WORK_DIR}/pipeline"
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "${prefix}/share/flexid/datasets/ist-prbs.csv not found")
  message(FATAL_ERROR "the installed pipeline did not look for its data in ${prefix}/share/flexid "
    "(exit ${rc}): ${out}${err}")
endif()
file(REMOVE_RECURSE "${WORK_DIR}")
