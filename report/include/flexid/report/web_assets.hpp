#pragma once
// The front-end files inlined into flexid's pages (report/CMakeLists.txt embeds them at build
// time): uPlot from npm (report/web/package-lock.json) and flexid's own scripts. The report
// library owns them; the live view's page (live/server.hpp) uses the same copies.
#include <string_view>

namespace flexid::report::web {

std::string_view uplot_js();
std::string_view uplot_css();
std::string_view report_js();  ///< report/web/flexid-report.js: the reports' plots and tables.
std::string_view live_js();    ///< report/web/flexid-live.js: the live view's page.

}  // namespace flexid::report::web
