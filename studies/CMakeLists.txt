file(GLOB studies_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
flexid_add_library(studies SOURCES ${studies_sources}
  DEPS Eigen3::Eigen flexid::model flexid::datasets flexid::ident flexid::control flexid::rig
  PRIVATE_DEPS Threads::Threads)
