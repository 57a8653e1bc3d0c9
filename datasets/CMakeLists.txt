file(GLOB datasets_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
flexid_add_library(datasets SOURCES ${datasets_sources}
  DEPS Eigen3::Eigen flexid::model
  PRIVATE_DEPS flexid::opencv_core flexid::sodium flexid::libyaml flexid::zstd flexid::zlib)
