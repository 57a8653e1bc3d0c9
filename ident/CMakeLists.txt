file(GLOB ident_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
flexid_add_library(ident SOURCES ${ident_sources}
  DEPS Eigen3::Eigen flexid::model flexid::datasets
  PRIVATE_DEPS Ceres::ceres)
