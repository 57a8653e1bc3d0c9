# Imported targets for the dependencies that ship no CMake config (Debian 12 packages
# libopencv-core-dev, libsodium-dev, libyaml-dev, libfftw3-dev, zlib1g-dev) and for zstd, whose
# Debian config names its targets differently across releases; pkg-config finds all of them alike. Included by
# cmake/FlexidDependencies.cmake when flexid is built and by flexidConfig.cmake when another project uses an installed flexid, so
# both link the same libraries under the same names.
find_package(PkgConfig REQUIRED)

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

# FFTW (libfftw3-dev): the FFTs of the frequency-response estimates (model/fft.hpp wraps it
# once). Found through pkg-config.
pkg_check_modules(FLEXID_FFTW3 REQUIRED IMPORTED_TARGET fftw3>=3.3)
if(NOT TARGET flexid::fftw3)
  add_library(flexid::fftw3 INTERFACE IMPORTED)
  target_link_libraries(flexid::fftw3 INTERFACE PkgConfig::FLEXID_FFTW3)
endif()

# zstd (libzstd-dev) and zlib (zlib1g-dev): MCAP recordings' chunk compression and their CRC-32
# (datasets/mcap.hpp).
pkg_check_modules(FLEXID_ZSTD REQUIRED IMPORTED_TARGET libzstd>=1.4)
if(NOT TARGET flexid::zstd)
  add_library(flexid::zstd INTERFACE IMPORTED)
  target_link_libraries(flexid::zstd INTERFACE PkgConfig::FLEXID_ZSTD)
endif()
pkg_check_modules(FLEXID_ZLIB REQUIRED IMPORTED_TARGET zlib>=1.2)
if(NOT TARGET flexid::zlib)
  add_library(flexid::zlib INTERFACE IMPORTED)
  target_link_libraries(flexid::zlib INTERFACE PkgConfig::FLEXID_ZLIB)
endif()
