file(GLOB control_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
flexid_add_library(control SOURCES ${control_sources}
  DEPS Eigen3::Eigen flexid::model)
