file(GLOB rig_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
flexid_add_library(rig SOURCES ${rig_sources}
  DEPS Eigen3::Eigen flexid::model flexid::datasets flexid::ident flexid::control Threads::Threads
  PRIVATE_DEPS flexid::sodium)
