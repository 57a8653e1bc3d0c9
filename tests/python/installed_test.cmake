# ctest -R Python.Installed: `cmake --install` into a scratch prefix puts the package flexid into
# PREFIX/FLEXID_PYTHON_INSTALL_DIR, and an interpreter pointed there imports it (not the build
# tree's) and reads a shipped log with it.
# Arguments: -DBUILD_DIR= -DSOURCE_DIR= -DWORK_DIR= -DPYTHON= -DSITE_DIR= (relative to the prefix)
cmake_minimum_required(VERSION 3.22)
file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")
execute_process(COMMAND ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}"
  RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc}): ${err}")
endif()
set(site "${prefix}/${SITE_DIR}")
if(NOT EXISTS "${site}/flexid/__init__.py")
  message(FATAL_ERROR "the install has no ${SITE_DIR}/flexid/__init__.py")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${site} PYTHONDONTWRITEBYTECODE=1
  ${PYTHON} -c "import flexid, sys; assert flexid.__file__.startswith(sys.argv[1]), flexid.__file__; print(len(flexid.read_log(sys.argv[2])['time_s']))"
  "${site}" "${SOURCE_DIR}/datasets/ist-prbs.csv"
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0 OR NOT out MATCHES "^51[0-9][0-9]")
  message(FATAL_ERROR "the installed package did not import or read the log (${rc}): ${out}${err}")
endif()
file(REMOVE_RECURSE "${WORK_DIR}")
