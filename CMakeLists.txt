cmake_minimum_required(VERSION 3.22)
project(flexid VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BUILD_TESTING "Build the unit tests" ON)
option(FLEXID_BUILD_BENCHMARKS "Build the Google Benchmark programs in bench/" ON)
option(FLEXID_SANITIZERS "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# Off by default: a portable x86-64 binary (SSE2). On: code for this machine's CPU only (AVX2,
# FMA where present), for a lab PC that builds and runs flexid itself; docs/benchmarks.md shows
# both.
option(FLEXID_NATIVE "Compile for the building machine's CPU (-march=native)" OFF)
# The Python module `flexid` (python/, docs/python.md): pybind11 bindings of the libraries.
option(FLEXID_PYTHON "Build the Python module flexid (pybind11; docs/python.md)" OFF)
if(FLEXID_PYTHON)
  # The static libraries are linked into a shared Python extension: position-independent code.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
  # The Debian interpreter is the one pybind11-dev, python3-numpy and python3-pytest belong to; a
  # python3 earlier on PATH (pyenv, a virtualenv) may lack them. -DPython3_EXECUTABLE=... overrides.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development REQUIRED)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG REQUIRED)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
# Where an installed flexid keeps the shipped logs and scenario files (relative to the prefix;
# the executable finds them from its own location; README "Installing").
set(FLEXID_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/flexid)
include(FlexidDependencies)
include(FlexidHelpers)

if(FLEXID_SANITIZERS)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(FLEXID_NATIVE)
  add_compile_options(-march=native)
endif()

# The generated flexid/version.hpp (FLEXID_VERSION), public through flexid::model.
configure_file(cmake/version.hpp.in ${PROJECT_BINARY_DIR}/generated/include/flexid/version.hpp @ONLY)

# Dependencies flow one way: datasets, model -> ident, control -> rig -> studies; report -> cli.
add_subdirectory(model)
add_subdirectory(datasets)
add_subdirectory(ident)
add_subdirectory(control)
add_subdirectory(rig)
add_subdirectory(studies)
add_subdirectory(report)
add_subdirectory(live)
add_subdirectory(cli)
if(FLEXID_PYTHON)
  add_subdirectory(python)
endif()

# The CMake package: install(EXPORT) of the seven libraries as flexid::NAME, flexidConfig.cmake
# and its version file, the executable, and the shipped logs and scenario files.
include(CMakePackageConfigHelpers)
set(FLEXID_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/flexid)
install(FILES ${PROJECT_BINARY_DIR}/generated/include/flexid/version.hpp
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/flexid)
install(EXPORT flexidTargets NAMESPACE flexid:: DESTINATION ${FLEXID_INSTALL_CMAKEDIR})
configure_package_config_file(cmake/flexidConfig.cmake.in ${PROJECT_BINARY_DIR}/flexidConfig.cmake
  INSTALL_DESTINATION ${FLEXID_INSTALL_CMAKEDIR} PATH_VARS FLEXID_INSTALL_DATADIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/flexidConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/flexidConfig.cmake ${PROJECT_BINARY_DIR}/flexidConfigVersion.cmake
  cmake/FlexidImportedTargets.cmake DESTINATION ${FLEXID_INSTALL_CMAKEDIR})
install(DIRECTORY datasets/ DESTINATION ${FLEXID_INSTALL_DATADIR}/datasets
  FILES_MATCHING PATTERN "*.csv" PATTERN "*.yaml"
  PATTERN "src" EXCLUDE PATTERN "include" EXCLUDE)
install(DIRECTORY scenarios/ DESTINATION ${FLEXID_INSTALL_DATADIR}/scenarios)

if(BUILD_TESTING)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FLEXID_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
option(FLEXID_FUZZ "Build the libFuzzer targets in fuzz/ (clang only)" OFF)
if(FLEXID_FUZZ)
  add_subdirectory(fuzz)
endif()
