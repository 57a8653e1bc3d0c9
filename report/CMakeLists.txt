file(GLOB report_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)

# The interactive report's scripts and styles, inlined into every report so that it opens
# offline: uPlot from npm (pinned by report/web/package-lock.json, installed by
# scripts/setup.sh with npm ci) and flexid's own report script.
set(web ${CMAKE_CURRENT_SOURCE_DIR}/web)
set(uplot_dist ${web}/node_modules/uplot/dist)
if(NOT EXISTS ${uplot_dist}/uPlot.iife.min.js)
  message(FATAL_ERROR "report/web/node_modules/uplot is missing: run scripts/setup.sh "
                      "(it runs npm ci in report/web, from package-lock.json)")
endif()
set(web_files
  kUplotJs=${uplot_dist}/uPlot.iife.min.js
  kUplotCss=${uplot_dist}/uPlot.min.css
  kUplotPackageJson=${web}/node_modules/uplot/package.json
  kReportJs=${web}/flexid-report.js
  kLiveJs=${web}/flexid-live.js)
set(web_paths ${web_files})
list(TRANSFORM web_paths REPLACE "^[A-Za-z]+=" "")
set(web_assets ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
add_custom_command(OUTPUT ${web_assets}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${web_assets} -DNAMESPACE=flexid::report::web
          "-DFILES=${web_files}" -P ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${web_paths} ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "Embedding uPlot and the report script"
  VERBATIM)

flexid_add_library(report SOURCES ${report_sources} ${web_assets}
  DEPS Eigen3::Eigen flexid::model flexid::datasets flexid::ident
  PRIVATE_DEPS flexid::control)
