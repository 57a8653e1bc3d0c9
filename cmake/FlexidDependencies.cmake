# Every dependency is a Debian 12 package installed by scripts/setup.sh.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(SUNDIALS 6.4 REQUIRED COMPONENTS cvodes nvecserial sunmatrixdense sunlinsoldense)
find_package(CLI11 2.1 REQUIRED)
find_package(Threads REQUIRED)

# libopencv-core-dev ships no CMake config: find the library and headers ourselves and wrap
# them in one imported target. OpenCV is used only for matrix/YAML file IO (cv::FileStorage).
find_library(FLEXID_OPENCV_CORE_LIBRARY NAMES opencv_core REQUIRED)
find_path(FLEXID_OPENCV_INCLUDE_DIR NAMES opencv2/core.hpp PATHS /usr/include/opencv4 REQUIRED)
if(NOT TARGET flexid::opencv_core)
  add_library(flexid::opencv_core UNKNOWN IMPORTED)
  set_target_properties(flexid::opencv_core PROPERTIES
    IMPORTED_LOCATION "${FLEXID_OPENCV_CORE_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${FLEXID_OPENCV_INCLUDE_DIR}")
endif()

# libsodium (libsodium-dev): HMAC-SHA-256 of the authenticated rig protocol, its nonces and
# keys, and the one SHA-256 of file provenance. Found through pkg-config, wrapped once.
find_package(PkgConfig REQUIRED)
pkg_check_modules(FLEXID_SODIUM REQUIRED IMPORTED_TARGET libsodium>=1.0.18)
if(NOT TARGET flexid::sodium)
  add_library(flexid::sodium INTERFACE IMPORTED)
  target_link_libraries(flexid::sodium INTERFACE PkgConfig::FLEXID_SODIUM)
endif()

# libyaml (libyaml-dev): the YAML reader of every flexid document (datasets/yaml_io.hpp), in
# place of OpenCV's parser, which hangs and crashes on crafted input.
pkg_check_modules(FLEXID_LIBYAML REQUIRED IMPORTED_TARGET yaml-0.1>=0.2)
if(NOT TARGET flexid::libyaml)
  add_library(flexid::libyaml INTERFACE IMPORTED)
  target_link_libraries(flexid::libyaml INTERFACE PkgConfig::FLEXID_LIBYAML)
endif()

if(BUILD_TESTING)
  find_package(GTest REQUIRED)
endif()
if(FLEXID_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
