file(GLOB report_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
flexid_add_library(report SOURCES ${report_sources}
  DEPS Eigen3::Eigen flexid::model flexid::datasets flexid::ident
  PRIVATE_DEPS flexid::control)
