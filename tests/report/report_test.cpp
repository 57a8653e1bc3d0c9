// The report library on in-memory data: run metrics against closed forms, the HTML building
// blocks against what a browser and a shell make of them, and gnuplot's SVG.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "flexid/datasets/dataset.hpp"
#include "flexid/report/html.hpp"
#include "flexid/report/run_report.hpp"

namespace flexid::report {
namespace {

namespace col = datasets::columns;

// A log of 2 s at 1 kHz: the tip follows a zero reference with error A sin(2 pi 5 t) (ten whole
// periods), the applied torque peaks at 0.8 N m while the command reached 1.5 N m (before the
// limiter), the loop period peaks at 3 ms once, and a trip column rises twice.
datasets::Dataset synthetic_run() {
  const int n = 2000;
  const double ts = 1e-3, a = 0.004;
  std::vector<std::string> names = {std::string(col::kTime),
                                    std::string(col::kTip),
                                    std::string(col::kTipReference),
                                    std::string(col::kTorque),
                                    std::string(col::kTorqueCommand),
                                    "ctrl_loop_period_s",
                                    "safety_trip_1"};
  Eigen::MatrixXd d(n, names.size());
  for (int k = 0; k < n; ++k) {
    const double t = k * ts;
    d(k, 0) = t;
    d(k, 1) = a * std::sin(2.0 * M_PI * 5.0 * t);
    d(k, 2) = 0.0;
    d(k, 3) = 0.8 * std::cos(2.0 * M_PI * t);
    d(k, 4) = k == 700 ? -1.5 : 0.0;
    d(k, 5) = k == 1234 ? 3e-3 : 1e-3;
    d(k, 6) = (k >= 100 && k < 150) || k >= 1900 ? 1.0 : 0.0;
  }
  datasets::Dataset log(names, d, ts);
  log.metadata["extra.rig_timing_deadline_misses"] = "7";
  return log;
}

TEST(MeasureRun, TrackingErrorOfASineIsItsAmplitudeOverRootTwoAndItsPeak) {
  std::vector<std::string> warnings;
  const RunMetrics m = measure_run(synthetic_run(), "sine", warnings);
  EXPECT_TRUE(warnings.empty());
  EXPECT_EQ(m.name, "sine");
  EXPECT_NEAR(m.duration_s, 1.999, 1e-12);
  // Ten whole periods sampled 200 times each: the mean of sin^2 is exactly 1/2.
  EXPECT_NEAR(m.rms_tracking_error_m, 0.004 / std::sqrt(2.0), 1e-12);
  // sin peaks at t = 0.05 s + k 0.2 s, a sample instant.
  EXPECT_NEAR(m.peak_tracking_error_m, 0.004, 1e-12);
}

TEST(MeasureRun, PeakTorqueIsTheAppliedOneAndLoopTimeTheLargestPeriod) {
  std::vector<std::string> warnings;
  const RunMetrics m = measure_run(synthetic_run(), "run", warnings);
  EXPECT_NEAR(m.peak_torque_n_m, 0.8, 1e-12);  // not the command's 1.5: the arm got 0.8
  EXPECT_DOUBLE_EQ(m.max_loop_time_s, 3e-3);
  EXPECT_EQ(m.deadline_misses, 7);
}

TEST(MeasureRun, EachRisingEdgeOfASafetyColumnIsOneEventAtItsTime) {
  std::vector<std::string> warnings;
  const RunMetrics m = measure_run(synthetic_run(), "run", warnings);
  ASSERT_EQ(m.safety_events, 2);
  ASSERT_EQ(m.events.size(), 2u);
  EXPECT_EQ(m.events[0].source, "safety_trip_1");
  EXPECT_DOUBLE_EQ(m.events[0].time_s, 0.1);
  EXPECT_DOUBLE_EQ(m.events[1].time_s, 1.9);
}

TEST(MeasureRun, ALogWithoutTipColumnsHasNoTrackingErrorAndSaysSo) {
  datasets::Dataset log({std::string(col::kTime), std::string(col::kTorque)},
                        Eigen::MatrixXd::Zero(10, 2), 1e-3);
  log.metadata["extra.rig_timing_deadline_misses"] = "many";
  log.metadata["extra.rig_fault"] = "watchdog: no sensor packet for 20 ms";
  std::vector<std::string> warnings;
  const RunMetrics m = measure_run(log, "rig", warnings);
  EXPECT_TRUE(std::isnan(m.rms_tracking_error_m));
  EXPECT_TRUE(std::isnan(m.max_loop_time_s));  // no timing column: unknown, not 0
  EXPECT_EQ(m.deadline_misses, -1);
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_NE(warnings[0].find("no tip_m and tip_ref_m"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[1].find("not a count: 'many'"), std::string::npos) << warnings[1];
  ASSERT_EQ(m.events.size(), 1u);  // the fault in the metadata
  EXPECT_EQ(m.events[0].text, "watchdog: no sensor packet for 20 ms");
}

TEST(DecimateMinMax, KeepsEveryBucketsExtremesSoASpikeSurvives) {
  std::vector<double> x(100000), y(100000);
  for (std::size_t i = 0; i < x.size(); ++i) {
    x[i] = static_cast<double>(i);
    y[i] = std::sin(1e-3 * x[i]);
  }
  y[54321] = 10.0;
  y[7777] = -10.0;
  decimate_min_max(x, y, 3000);
  EXPECT_LE(x.size(), 3000u);
  ASSERT_EQ(x.size(), y.size());
  EXPECT_TRUE(std::is_sorted(x.begin(), x.end()));  // original order kept
  EXPECT_NE(std::find(x.begin(), x.end(), 54321.0), x.end());
  EXPECT_NE(std::find(x.begin(), x.end(), 7777.0), x.end());
  EXPECT_EQ(*std::max_element(y.begin(), y.end()), 10.0);
  EXPECT_EQ(*std::min_element(y.begin(), y.end()), -10.0);
}

TEST(DecimateMinMax, LeavesShortSeriesAlone) {
  std::vector<double> x = {0, 1, 2}, y = {3, 4, 5};
  decimate_min_max(x, y, 4000);
  EXPECT_EQ(y, (std::vector<double>{3, 4, 5}));
}

// What /bin/sh makes of the quoted line is the argument vector it was made from.
TEST(ShellCommandLine, AShellSplitsTheQuotedLineBackIntoTheSameArguments) {
  const std::vector<std::string> argv = {"flexid", "report", "run",      "it's a log.csv",
                                         "--map",  "t=$t",   "a;b|c`d`", ""};
  const std::string line = shell_command_line(argv);
  FILE* p = popen(("set -- " + line + "; for a; do printf '%s\\n' \"$a\"; done").c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[256];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  pclose(p);
  std::string expected;
  for (const auto& a : argv) expected += a + "\n";
  EXPECT_EQ(out, expected) << line;
}

TEST(HtmlReport, TablesEscapeTextAndRightAlignNumbers) {
  HtmlReport html("t");
  html.table({"run", "error [m]", "verdict"}, {{"<b>x</b>", "1.5e-3", "pass"}}, "runs");
  const std::string s = html.str();
  EXPECT_NE(s.find("<td>&lt;b&gt;x&lt;/b&gt;</td>"), std::string::npos);
  EXPECT_NE(s.find("<td class=\"num\">1.5e-3</td>"), std::string::npos);
  EXPECT_NE(s.find("<td class=\"pass\">pass</td>"), std::string::npos);
  EXPECT_NE(s.find("<table id=\"runs\">"), std::string::npos);
}

TEST(FormatNumber, UsesSignificantDigitsAndADashForNaN) {
  EXPECT_EQ(format_number(0.000123456789, 4), "0.0001235");
  EXPECT_EQ(format_number(std::nan(""), 4), "\u2014");
}

TEST(ReadCsvTable, KeepsATrailingEmptyCellAndSkipsComments) {
  const auto path = std::filesystem::temp_directory_path() / "flexid-report-table.csv";
  std::ofstream(path) << "# scenarios\nrun,verdict,note\n1,pass,\n2,fail,torque\n";
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  read_csv_table(path.string(), header, rows);
  EXPECT_EQ(header, (std::vector<std::string>{"run", "verdict", "note"}));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"1", "pass", ""}));
  std::filesystem::remove(path);
}

TEST(RenderSvg, ReturnsOneSvgElementWithIdsPrefixedByThePlotsId) {
  Plot p;
  p.id = "step";
  p.title = "a & b";
  p.series.push_back({"y", {0, 1, 2}, {0, 1, 0}});
  const std::string svg = render_svg(p);
  EXPECT_EQ(svg.rfind("<svg", 0), 0u) << svg.substr(0, 80);
  EXPECT_EQ(svg.find("<?xml"), std::string::npos);
  // Every id gnuplot wrote is now "step-...", so two plots in one page cannot collide.
  const std::regex id_attr("\\bid=\"([^\"]*)\"");
  int ids = 0;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), id_attr);
       it != std::sregex_iterator(); ++it, ++ids) {
    EXPECT_EQ((*it)[1].str().rfind("step-", 0), 0u) << (*it)[1].str();
  }
  EXPECT_GT(ids, 0);
}

TEST(RenderSvg, RejectsSeriesOfUnequalLengthNamingThePlotAndSeries) {
  Plot p;
  p.id = "bad";
  p.series.push_back({"torque", {0, 1, 2}, {0, 1}});
  try {
    render_svg(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "plot bad, series 'torque': x has 3 values, y 2");
  }
  p.id = "Bad Id";
  EXPECT_THROW(render_svg(p), std::invalid_argument);
}

// The interactive plot's data: what a JSON parser reads back is the plot, to 9 digits.
TEST(PlotJson, ParsesBackToTheSeriesWithGapsAsNullAndSharedVectorsStoredOnce) {
  Plot p;
  p.id = "fit";
  p.title = "tip </script><!-- & \"quotes\"";
  p.x_label = "time [s]";
  p.log_y = true;
  p.horizontal_lines = {-0.5, 0.5};
  const std::vector<double> t = {0.0, 1e-3, 2e-3, 3e-3};
  p.series.push_back({"measured", t, {1.0, std::nan(""), -2.5e-7, 123456.789}});
  p.series.push_back({"model", t, {0.1, 0.2, 0.3, 0.4}, SeriesStyle::kSteps, 2, 0x1f77b4, true});
  const std::string text = plot_json(p);
  // Inlined in a <script>: the closing tag and an HTML comment opener cannot appear.
  EXPECT_EQ(text.find("</"), std::string::npos);
  EXPECT_EQ(text.find("<!--"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(text);
  EXPECT_EQ(j["title"], p.title);
  EXPECT_EQ(j["log_y"], true);
  EXPECT_EQ(j["hlines"], nlohmann::json::array({-0.5, 0.5}));
  ASSERT_EQ(j["series"].size(), 2u);
  // The two series share their time vector: one column for it, one per y.
  EXPECT_EQ(j["columns"].size(), 3u);
  EXPECT_EQ(j["series"][0]["x"], j["series"][1]["x"]);
  const auto& y0 = j["columns"][j["series"][0]["y"].get<int>()];
  EXPECT_TRUE(y0[1].is_null());
  EXPECT_DOUBLE_EQ(y0[2].get<double>(), -2.5e-7);
  EXPECT_DOUBLE_EQ(y0[3].get<double>(), 123456.789);
  EXPECT_EQ(j["series"][1]["style"], "steps");
  EXPECT_EQ(j["series"][1]["color"], "#1f77b4");
  EXPECT_EQ(j["series"][1]["dashed"], true);
  EXPECT_TRUE(j["series"][0]["color"].is_null());
}

TEST(PlotJson, KeepsNineSignificantDigits) {
  Plot p;
  p.id = "digits";
  p.series.push_back({"y", {1.0}, {3.14159265358979}});
  const nlohmann::json j = nlohmann::json::parse(plot_json(p));
  EXPECT_NEAR(j["columns"][1][0].get<double>(), 3.14159265358979, 5e-9);
  p.series[0].y = {1.0, 2.0};
  EXPECT_THROW(plot_json(p), std::invalid_argument);
}

// An interactive report inlines uPlot and its data, a static one neither.
TEST(HtmlReport, InteractiveReportInlinesUplotAndEachPlotsDataStaticOneTheSvg) {
  Plot p;
  p.id = "step";
  p.series.push_back({"y", {0, 1, 2}, {0, 1, 0}});
  HtmlReport interactive("r");
  interactive.plot(p);
  const std::string a = interactive.str();
  EXPECT_NE(a.find("https://github.com/leeoniya/uPlot (v" + uplot_version() + ")"),
            std::string::npos);
  EXPECT_NE(a.find("<figure class=\"plot\" id=\"step\" data-series=\"1\" data-plot>"),
            std::string::npos);
  EXPECT_NE(a.find("<script type=\"application/json\" class=\"plot-data\">{\"id\":\"step\""),
            std::string::npos);
  EXPECT_EQ(a.find("<svg"), std::string::npos);
  EXPECT_EQ(uplot_version(), "1.6.32");  // report/web/package.json pins it
  HtmlReport fixed("r", PlotRendering::kStatic);
  fixed.plot(p);
  const std::string b = fixed.str();
  EXPECT_EQ(b.find("<script"), std::string::npos);
  EXPECT_NE(b.find("<svg"), std::string::npos);
}

}  // namespace
}  // namespace flexid::report
