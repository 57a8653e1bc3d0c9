// flexid report model|run end to end: numbers in the report against independent computations,
// provenance hashes against sha256sum, and every report opened in headless Chromium.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/version.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::slurp;
using flexid::test::TempDir;
namespace ds = flexid::datasets;

std::string shell(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

bool have_chromium() { return !shell("command -v chromium 2>/dev/null").empty(); }

std::string chromium(const std::string& args) {
  return "timeout 120 chromium --headless --no-sandbox --disable-gpu --disable-quic "
         "--no-first-run --disable-background-networking --disable-component-update "
         "--disable-sync --user-data-dir=$(mktemp -d) " +
         args;
}

struct BrowserResult {
  std::string dom;
  std::vector<std::string> console;  ///< Console messages.
};

// playwright-core needs Node.js 20 or later (its package's engines field).
bool have_browser_driver() {
  return have_chromium() &&
         !shell(
              "node -e 'process.exit(parseInt(process.versions.node) >= 20 ? 0 : 1)' "
              "2>/dev/null && echo yes")
              .empty() &&
         std::ifstream(std::string(FLEXID_SOURCE_DIR) +
                       "/report/web/node_modules/playwright-core/package.json")
             .good();
}

// tests/report/browser_check.cjs: the report in headless Chromium through the DevTools
// protocol (playwright-core), as a reader sees it: console errors, what each plot drew, the
// smallest text on screen, and the results of mouse interactions (see the script's header).
nlohmann::json check_in_browser(const std::string& html_path, const std::string& args = {}) {
  const std::string src = FLEXID_SOURCE_DIR;
  const std::string out =
      shell("FLEXID_WEB_MODULES='" + src + "/report/web/node_modules' timeout 120 node '" + src +
            "/tests/report/browser_check.cjs' '" + html_path + "' " + args + " 2>&1");
  const std::size_t brace = out.rfind("\n{", out.size() - 2);
  const std::string json = out.substr(brace == std::string::npos ? 0 : brace + 1);
  try {
    return nlohmann::json::parse(json);
  } catch (const std::exception&) {
    ADD_FAILURE() << "browser_check failed: " << out;
    return nlohmann::json::object();
  }
}

// Every listed plot is drawn on a canvas with data in every series, and nothing was logged.
void expect_interactive_plots(const nlohmann::json& b, const std::vector<std::string>& ids) {
  ASSERT_TRUE(b.contains("plots"));
  EXPECT_TRUE(b["console"].empty()) << b["console"].dump();
  for (const auto& id : ids) {
    const auto it = std::find_if(b["plots"].begin(), b["plots"].end(),
                                 [&](const nlohmann::json& p) { return p["id"] == id; });
    ASSERT_NE(it, b["plots"].end()) << "plot " << id << " missing";
    EXPECT_EQ((*it)["rendering"], "canvas") << id;
    EXPECT_GT((*it)["series"].get<int>(), 0) << id;
    EXPECT_GT((*it)["points"].get<long>(), 0) << id;
  }
}

const nlohmann::json& plot_of(const nlohmann::json& b, const std::string& id) {
  for (const auto& p : b["plots"]) {
    if (p["id"] == id) return p;
  }
  static const nlohmann::json none = nlohmann::json::object();
  ADD_FAILURE() << "plot " << id << " missing";
  return none;
}

BrowserResult open_in_browser(const std::string& html_path, const TempDir& dir) {
  const std::string err = dir.file("chromium.err");
  BrowserResult r;
  r.dom = shell(chromium("--enable-logging=stderr --v=0 --dump-dom 'file://" + html_path + "' 2>'" +
                         err + "'"));
  std::istringstream is(slurp(err));
  for (std::string line; std::getline(is, line);) {
    if (line.find(":CONSOLE") != std::string::npos) r.console.push_back(line);
  }
  return r;
}

struct PixelStats {
  long width = 0, height = 0, non_white = 0, colours = 0;
};

// Screenshot of the page, then a second page that draws the PNG into a canvas and counts
// pixels: Chromium is the only dependency, no image library needed.
PixelStats screenshot_stats(const std::string& html_path, const TempDir& dir) {
  const std::string png = dir.file("shot.png");
  shell(chromium("--window-size=1280,2400 --hide-scrollbars --screenshot='" + png + "' 'file://" +
                 html_path + "' >/dev/null 2>&1"));
  const std::string b64 = shell("base64 -w0 '" + png + "'");
  const std::string checker = dir.file("pixels.html");
  std::ofstream(checker)
      << "<!DOCTYPE html><html><body><pre id=\"result\">pending</pre><script>\n"
         "const img = new Image();\n"
         "img.onload = () => { const c = document.createElement('canvas');\n"
         " c.width = img.width; c.height = img.height; const g = c.getContext('2d');\n"
         " g.drawImage(img, 0, 0); const d = g.getImageData(0, 0, c.width, c.height).data;\n"
         " let nonwhite = 0; const colours = new Set();\n"
         " for (let i = 0; i < d.length; i += 4) {\n"
         "  if (d[i] < 245 || d[i+1] < 245 || d[i+2] < 245) nonwhite++;\n"
         "  if (colours.size < 100000) colours.add((d[i] << 16) | (d[i+1] << 8) | d[i+2]); }\n"
         " document.getElementById('result').textContent = 'RESULT ' + c.width + ' ' +\n"
         "  c.height + ' ' + nonwhite + ' ' + colours.size + ' END'; };\n"
         "img.src = 'data:image/png;base64,"
      << b64 << "';\n</script></body></html>\n";
  const std::string dom = shell(
      chromium("--virtual-time-budget=10000 --dump-dom 'file://" + checker + "' 2>/dev/null"));
  PixelStats s;
  const std::size_t at = dom.find("RESULT ");
  if (at != std::string::npos) {
    std::istringstream is(dom.substr(at + 7));
    is >> s.width >> s.height >> s.non_white >> s.colours;
  }
  return s;
}

// The smallest rendered text in any plot of the report, in CSS px, in a window `width` px wide:
// a copy of the report with a script that multiplies each SVG text's font size by its element's
// scale on screen (getScreenCTM) and writes the minimum into the page.
double min_plot_text_px(const std::string& html_path, const TempDir& dir, int width) {
  const std::string probe = dir.file("text-probe.html");
  std::string html = slurp(html_path);
  const std::string script =
      "<script>\nwindow.addEventListener('load', () => { let min = 1e9, n = 0;\n"
      " for (const t of document.querySelectorAll('figure.plot svg text')) {\n"
      "  if (!t.textContent.trim()) continue;\n"
      "  const px = parseFloat(getComputedStyle(t).fontSize) * t.getScreenCTM().a;\n"
      "  if (px > 0) { min = Math.min(min, px); n++; } }\n"
      " const p = document.createElement('pre'); p.id = 'probe';\n"
      " p.textContent = 'MINTEXT ' + min + ' ' + n + ' END'; document.body.appendChild(p); });\n"
      "</script>\n";
  html.insert(html.rfind("</body>"), script);
  std::ofstream(probe) << html;
  const std::string dom = shell(chromium("--window-size=" + std::to_string(width) +
                                         ",1200 --virtual-time-budget=10000 --dump-dom 'file://" +
                                         probe + "' 2>/dev/null"));
  // The result's element, not the script's own text.
  const std::string mark = "<pre id=\"probe\">MINTEXT ";
  const std::size_t at = dom.find(mark);
  if (at == std::string::npos) return std::nan("");
  double px = 0.0;
  int texts = 0;
  std::istringstream(dom.substr(at + mark.size())) >> px >> texts;
  return texts > 0 ? px : std::nan("");
}

void expect_plots_in_dom(const std::string& dom, const std::vector<std::string>& ids) {
  for (const auto& id : ids) {
    const std::regex figure("<figure class=\"plot\" id=\"" + id + "\"[^>]*>\\s*<svg");
    EXPECT_TRUE(std::regex_search(dom, figure)) << "plot " << id << " missing from the DOM";
    // Drawn content: gnuplot draws every data series as a <path> inside the plot's <svg>.
    const std::size_t start = dom.find("id=\"" + id + "\"");
    const std::size_t end = dom.find("</figure>", start);
    ASSERT_NE(start, std::string::npos);
    const std::string svg = dom.substr(start, end - start);
    EXPECT_NE(svg.find("<path"), std::string::npos) << "plot " << id << " has no drawn path";
  }
}

// A known discrete second-order system, y = B/A u + e, with a random binary input.
struct KnownSystem {
  double a1 = -1.5, a2 = 0.7, b1 = 1.0, b2 = 0.5;  // poles 0.75 +- 0.37j
  double noise = 0.05;
};

// The log: time_s, torque_Nm, tip_m (tip_m is the output channel the models name).
void write_identification_log(const std::string& path, const KnownSystem& s, int n,
                              double* expected_fit) {
  std::mt19937 rng(7);
  std::bernoulli_distribution coin(0.5);
  std::normal_distribution<double> gauss(0.0, s.noise);
  Eigen::MatrixXd d(n, 3);
  Eigen::VectorXd clean(n), noisy(n);
  double u1 = 0, u2 = 0, y1 = 0, y2 = 0;
  for (int k = 0; k < n; ++k) {
    const double u = (k / 7) % 2 == 0 ? (coin(rng) ? 0.1 : -0.1) : (coin(rng) ? 0.1 : -0.1);
    const double y = -s.a1 * y1 - s.a2 * y2 + s.b1 * u1 + s.b2 * u2;
    clean(k) = y;
    noisy(k) = y + gauss(rng);
    d.row(k) << k * 1e-3, u, noisy(k);
    u2 = u1;
    u1 = u;
    y2 = y1;
    y1 = y;
  }
  // The true model's simulation is the noise-free output: its fit is 100 (1 - |e| / |y - mean|).
  const double mean = noisy.mean();
  *expected_fit = 100.0 * (1.0 - (noisy - clean).norm() / (noisy.array() - mean).matrix().norm());
  ds::Dataset data({"time_s", "torque_Nm", "tip_m"}, d, 1e-3);
  ds::LogMetadata meta;
  meta.sample_period_s = 1e-3;
  ds::write_log(path, data, meta);
}

void write_polynomial_model(const std::string& path, const KnownSystem& s, double scale_b) {
  ds::YamlWriter w;
  w.write("name", scale_b == 1.0 ? "true_arx" : "wrong_gain");
  w.write("method", "test fixture");
  w.write("a", std::vector<double>{1.0, s.a1, s.a2});
  w.write("b", std::vector<double>{0.0, s.b1 * scale_b, s.b2 * scale_b});
  w.write("nk", 1);
  w.write("Ts", 1e-3);
  w.write("parameter_std", std::vector<double>{0.01, 0.02, 0.03, 0.04});
  w.write("warnings", std::vector<std::string>{"fixture warning: excitation is binary"});
  w.save(path);
}

double table_number(const std::string& html, const std::string& row_start, int column,
                    const std::string& table_id = {}) {
  const std::size_t table = table_id.empty() ? 0 : html.find("id=\"" + table_id + "\"");
  if (table == std::string::npos) return std::nan("");
  const std::size_t at = html.find("<td>" + row_start + "</td>", table);
  if (at == std::string::npos) return std::nan("");
  std::size_t pos = at;
  for (int c = 0; c < column; ++c) pos = html.find("<td", pos + 1);
  const std::size_t open = html.find('>', pos) + 1;
  return std::stod(html.substr(open, html.find('<', open) - open));
}

class ReportModel : public ::testing::Test {
 protected:
  void SetUp() override {
    log_ = dir_.file("ident.csv");
    write_identification_log(log_, system_, 3000, &expected_fit_);
    write_polynomial_model(dir_.file("true_arx.yaml"), system_, 1.0);
    write_polynomial_model(dir_.file("wrong_gain.yaml"), system_, 1.3);
    out_ = dir_.file("model.html");
    const auto r = run_flexid("report model " + dir_.file("true_arx.yaml") + " " +
                              dir_.file("wrong_gain.yaml") + " --log " + log_ + " --out " + out_);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    html_ = slurp(out_);
  }
  TempDir dir_;
  KnownSystem system_;
  std::string log_, out_, html_;
  double expected_fit_ = 0;
  const std::vector<std::string> plots_ = {"fit-simulation",
                                           "fit-kstep",
                                           "residual-autocorrelation",
                                           "residual-cross-correlation",
                                           "pole-zero",
                                           "bode-magnitude",
                                           "bode-phase"};
};

TEST_F(ReportModel, TrueModelSimulationFitEqualsTheNoiseLimit) {
  // Column 3 of the fit table is the simulation fit %.
  EXPECT_NEAR(table_number(html_, "true_arx", 3), expected_fit_, 0.01);
  // 30 % too much gain fits clearly worse.
  EXPECT_LT(table_number(html_, "wrong_gain", 3), expected_fit_ - 5.0);
}

TEST_F(ReportModel, ListsParametersWithStandardDeviationsAndFitWarnings) {
  EXPECT_NE(html_.find("id=\"parameter-table\""), std::string::npos);
  EXPECT_NEAR(table_number(html_, "true_arx", 2, "parameter-table"), -1.5, 1e-12);  // a1
  EXPECT_NEAR(table_number(html_, "true_arx", 3, "parameter-table"), 0.01, 1e-12);  // its std
  EXPECT_NE(html_.find("fixture warning: excitation is binary"), std::string::npos);
  for (const auto& id : plots_) EXPECT_NE(html_.find("id=\"" + id + "\""), std::string::npos) << id;
  EXPECT_NE(html_.find("simulation fit"), std::string::npos);
  EXPECT_NE(html_.find("5-step prediction fit"), std::string::npos);
}

// The Bode plot carries the log's own frequency response (local rational, ident::estimate_frf)
// and its +-1 sigma band beside the models' curves, and says what it is.
TEST_F(ReportModel, OverlaysTheLogsMeasuredFrequencyResponseWithItsSigmaBand) {
  const std::size_t bode = html_.find("id=\"bode-magnitude\"");
  ASSERT_NE(bode, std::string::npos);
  EXPECT_NE(html_.find("measured (local rational (degree 2, 11 bins))", bode), std::string::npos);
  EXPECT_NE(html_.find("measured +-1 sigma", bode), std::string::npos);
  EXPECT_NE(html_.find("the log&#39;s measured frequency response (local rational"),
            std::string::npos);
}

// The fixture's models record standard deviations: their +-1 sigma band joins the Bode plot and
// their roots get confidence ellipses, in the s-plane by default.
TEST_F(ReportModel, DrawsTheModelsCovarianceAsABodeBandAndRootEllipsesInTheSPlane) {
  const std::size_t pz = html_.find("id=\"pole-zero\"");
  const std::size_t bode = html_.find("id=\"bode-magnitude\"");
  ASSERT_NE(pz, std::string::npos);
  ASSERT_NE(bode, std::string::npos);
  EXPECT_NE(html_.find("Pole-zero map (s-plane)"), std::string::npos);
  EXPECT_NE(html_.find("true_arx +-1 sigma", pz), std::string::npos);
  EXPECT_NE(html_.find("true_arx +-1 sigma", bode), std::string::npos);
  EXPECT_NE(html_.find("confidence ellipses of the roots"), std::string::npos);
  EXPECT_NE(html_.find("its +-1 sigma band from the parameter covariance"), std::string::npos);
}

TEST_F(ReportModel, ZPlaneOnRequest) {
  const std::string out = dir_.file("z.html");
  const auto r = run_flexid("report model " + dir_.file("true_arx.yaml") + " --log " + log_ +
                            " --pz-plane z --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string html = slurp(out);
  EXPECT_NE(html.find("Pole-zero map (z-plane)"), std::string::npos);
  const auto bad = run_flexid("report model " + dir_.file("true_arx.yaml") + " --log " + log_ +
                              " --pz-plane w --out " + dir_.file("w.html"));
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find("--pz-plane"), std::string::npos) << bad.output;
}

TEST_F(ReportModel, ProvenanceHashesMatchSha256sum) {
  for (const std::string f : {dir_.file("true_arx.yaml"), log_, ds::sidecar_path(log_)}) {
    const std::string expected = shell("sha256sum '" + f + "'").substr(0, 64);
    ASSERT_EQ(expected.size(), 64u);
    EXPECT_NE(html_.find("<td class=\"path\">" + f + "</td>"), std::string::npos) << f;
    EXPECT_NE(html_.find("<code>" + expected + "</code>"), std::string::npos) << f;
  }
  EXPECT_NE(html_.find("report model"), std::string::npos);
  EXPECT_NE(html_.find(std::string("id=\"flexid-version\">") + FLEXID_VERSION), std::string::npos);
}

TEST_F(ReportModel, OpensInHeadlessChromiumWithEveryPlotDrawnAndNoConsoleError) {
  if (!have_browser_driver()) GTEST_SKIP() << "chromium or report/web's npm packages missing";
  const nlohmann::json b = check_in_browser(out_);
  expect_interactive_plots(b, plots_);
  // Full resolution: the measured output and both models' simulations, every one of the log's
  // 3000 samples (the static SVG kept at most 4000 points per series).
  EXPECT_EQ(plot_of(b, "fit-simulation")["points"], 3 * 3000);
  EXPECT_EQ(plot_of(b, "pole-zero")["mode"], "xy");
  EXPECT_EQ(plot_of(b, "bode-magnitude")["mode"], "x");
  const PixelStats px = screenshot_stats(out_, dir_);
  ASSERT_GT(px.width, 0) << "no screenshot";
  EXPECT_GT(px.non_white, px.width * px.height / 50) << "screenshot is (nearly) blank";
  EXPECT_GT(px.colours, 16);
}

// Issue 20: text in the plots (axis labels on the canvas at its on-screen scale, legends,
// titles) is 12 px or more in a 1280 px and a 1920 px window, full-width plots and the
// half-width ones of a row alike.
TEST_F(ReportModel, PlotTextIsAtLeastTwelvePixelsAt1280And1920PixelWindows) {
  if (!have_browser_driver()) GTEST_SKIP() << "chromium or report/web's npm packages missing";
  for (int width : {1280, 1920}) {
    const nlohmann::json b = check_in_browser(out_, "--width " + std::to_string(width));
    ASSERT_TRUE(b.contains("min_text_px")) << b.dump();
    EXPECT_GE(b["min_text_px"].get<double>(), 12.0) << "at " << width << " px";
    for (const auto& p : b["plots"]) EXPECT_NEAR(p["scale"].get<double>(), 1.0, 1e-6) << p["id"];
  }
}

// Issue 20: a mouse drag across the middle third of a plot zooms to that third (as the
// DevTools protocol's mouse events deliver it, not a call into the page), a wheel step zooms
// further in about the cursor, a double-click restores the full range.
TEST_F(ReportModel, DragAndWheelZoomTheVisibleRangeAndDoubleClickRestoresIt) {
  if (!have_browser_driver()) GTEST_SKIP() << "chromium or report/web's npm packages missing";
  const nlohmann::json b = check_in_browser(out_, "--zoom fit-simulation");
  ASSERT_TRUE(b.contains("zoom")) << b.dump();
  const auto range = [&](const char* k) {
    return std::pair(b["zoom"][k][0].get<double>(), b["zoom"][k][1].get<double>());
  };
  const auto [t0, t1] = range("before");
  const auto [d0, d1] = range("dragged");
  const auto [w0, w1] = range("wheeled");
  const auto [r0, r1] = range("reset");
  const double span = t1 - t0;
  EXPECT_NEAR(d0, t0 + span / 3, 0.02 * span);
  EXPECT_NEAR(d1, t0 + 2 * span / 3, 0.02 * span);
  EXPECT_LT(w1 - w0, 0.85 * (d1 - d0));  // one wheel step zooms by 0.8
  EXPECT_GT(w0, d0);
  EXPECT_LT(w1, d1);
  EXPECT_DOUBLE_EQ(r0, t0);
  EXPECT_DOUBLE_EQ(r1, t1);
}

// A click on a legend entry hides its series; hovering reads out values under the cursor.
TEST_F(ReportModel, LegendClickHidesASeriesAndHoverReadsOutValues) {
  if (!have_browser_driver()) GTEST_SKIP() << "chromium or report/web's npm packages missing";
  const nlohmann::json b =
      check_in_browser(out_, "--toggle fit-simulation --hover fit-simulation --hover pole-zero");
  ASSERT_TRUE(b.contains("toggle")) << b.dump();
  EXPECT_TRUE(b["toggle"]["hidden"].get<bool>()) << b["toggle"].dump();
  ASSERT_TRUE(b.contains("hover")) << b.dump();
  // Time plot: the legend shows the cursor's time and each series' value there.
  const auto& t = b["hover"]["fit-simulation"];
  EXPECT_NEAR(std::stod(t["x"].get<std::string>()), t["expected_x"].get<double>(),
              0.01 * t["x_span"].get<double>());
  EXPECT_GE(t["values"].size(), 3u);
  // Pole-zero map: the nearest root's label and coordinates.
  const std::string pz = b["hover"]["pole-zero"]["readout"];
  EXPECT_NE(pz.find("real [rad/s]"), std::string::npos) << pz;
  EXPECT_NE(pz.find("imaginary [rad/s]"), std::string::npos) << pz;
}

// Issue 20: printed to A4 (Chromium's own PDF), the plots are redrawn at the printable width
// (210 mm less 2 x 10 mm margins = 718 px at 96 dpi) and the report spans several pages.
TEST_F(ReportModel, PrintsToA4WithThePlotsWithinThePrintableWidth) {
  if (!have_browser_driver()) GTEST_SKIP() << "chromium or report/web's npm packages missing";
  const nlohmann::json b = check_in_browser(out_, "--print '" + dir_.file("report.pdf") + "'");
  ASSERT_TRUE(b.contains("print")) << b.dump();
  EXPECT_GT(b["print"]["widest_plot_px"].get<double>(), 300.0);
  EXPECT_LE(b["print"]["widest_plot_px"].get<double>(), 718.0);
  EXPECT_LE(b["print"]["widest_table_px"].get<double>(), 718.0);
  EXPECT_GE(b["print"]["pdf_pages"].get<int>(), 2);
}

// --static: the gnuplot SVG report without any script, still readable at 12 px.
TEST_F(ReportModel, StaticReportIsGnuplotSvgWithoutScript) {
  const std::string out = dir_.file("static.html");
  const auto r = run_flexid("report model " + dir_.file("true_arx.yaml") + " --log " + log_ +
                            " --static --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string html = slurp(out);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  if (!have_chromium()) GTEST_SKIP() << "chromium is not installed (scripts/setup.sh installs it)";
  const BrowserResult b = open_in_browser(out, dir_);
  EXPECT_TRUE(b.console.empty()) << b.console.front();
  expect_plots_in_dom(b.dom, plots_);
  for (int width : {1280, 1920}) {
    EXPECT_GE(min_plot_text_px(out, dir_, width), 12.0) << "at " << width << " px";
  }
}

// The probe itself: an 11 px text in an SVG drawn at half its size reads as 5.5 px.
TEST(ReportBrowserCheck, TextProbeMeasuresRenderedSize) {
  if (!have_chromium()) GTEST_SKIP() << "chromium is not installed (scripts/setup.sh installs it)";
  TempDir dir;
  const std::string page = dir.file("small.html");
  std::ofstream(page) << "<!DOCTYPE html><html><body><figure class=\"plot\">"
                         "<svg width=\"430\" height=\"170\" viewBox=\"0 0 860 340\">"
                         "<text x=\"10\" y=\"20\" font-size=\"11\">label</text></svg>"
                         "</figure></body></html>\n";
  EXPECT_NEAR(min_plot_text_px(page, dir, 1280), 5.5, 0.01);
}

TEST(ReportBrowserCheck, DetectsConsoleErrorsAndBlankPages) {
  // The checks above would be vacuous if they could not fail: a page with a script error and
  // a blank page must be caught.
  if (!have_chromium()) GTEST_SKIP() << "chromium is not installed (scripts/setup.sh installs it)";
  TempDir dir;
  const std::string bad = dir.file("bad.html");
  std::ofstream(bad) << "<!DOCTYPE html><html><body><script>undefined_function();</script>"
                        "</body></html>";
  EXPECT_FALSE(open_in_browser(bad, dir).console.empty());
  const PixelStats px = screenshot_stats(bad, dir);
  ASSERT_GT(px.width, 0);
  EXPECT_LT(px.non_white, px.width * px.height / 50);
}

TEST(ReportModelErrors, MissingColumnFailsNamingIt) {
  TempDir dir;
  double fit;
  write_identification_log(dir.file("l.csv"), KnownSystem{}, 200, &fit);
  write_polynomial_model(dir.file("m.yaml"), KnownSystem{}, 1.0);
  const auto r = run_flexid("report model " + dir.file("m.yaml") + " --log " + dir.file("l.csv") +
                            " --output gauge2_per_m --out " + dir.file("r.html"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("gauge2_per_m"), std::string::npos) << r.output;
  EXPECT_FALSE(std::ifstream(dir.file("r.html")).good());
}

// Two closed-loop runs with known error signals.
void write_run_log(const std::string& path, double error_amplitude, bool with_gamma) {
  const int n = 2000;
  std::vector<std::string> names = {
      "time_s", "torque_cmd_Nm", "torque_Nm",          "joint_angle_rad",
      "tip_m",  "tip_ref_m",     "ctrl_loop_period_s", "ctrl_safety_1"};
  if (with_gamma) {
    names.push_back("ctrl_gamma_1");
    names.push_back("ctrl_gamma_ref_1");
  }
  Eigen::MatrixXd d(n, names.size());
  for (int k = 0; k < n; ++k) {
    const double t = k * 1e-3;
    const double ref = -0.35 * std::min(1.0, t / 1.5);
    const double e = error_amplitude * std::sin(2 * M_PI * 3 * t);
    d(k, 0) = t;
    d(k, 1) = 0.2 * std::cos(t);
    d(k, 2) = std::clamp(d(k, 1), -0.15, 0.15);
    d(k, 3) = (ref - e) / 0.575;
    d(k, 4) = ref - e;
    d(k, 5) = ref;
    d(k, 6) = 1e-3 + 1e-5 * (k % 3);
    d(k, 7) = (k >= 1200 && k < 1300) ? 1.0 : 0.0;
    if (with_gamma) {
      d(k, 8) = std::min(1.0, 0.6 * t);
      d(k, 9) = std::min(1.0, 0.5 * t);
    }
  }
  ds::LogMetadata meta;
  meta.sample_period_s = 1e-3;
  ds::write_log(path, ds::Dataset(names, d, 1e-3), meta);
}

TEST(ReportRun, ShowsRunsSideBySideWithTheirTrackingErrorsAndOpensInChromium) {
  TempDir dir;
  write_run_log(dir.file("inversion.csv"), 0.002, false);
  write_run_log(dir.file("pf_imc.csv"), 0.004, true);
  std::ofstream(dir.file("summary.csv")) << "controller,scenario,rms_error_m,pass\n"
                                            "inversion,nominal,0.0014,pass\n";
  const std::string out = dir.file("run.html");
  const auto r =
      run_flexid("report run " + dir.file("inversion.csv") + " " + dir.file("pf_imc.csv") +
                 " --summary " + dir.file("summary.csv") + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string html = slurp(out);
  // RMS of a sine of amplitude A over whole periods is A / sqrt(2) (2 s = 6 periods of 3 Hz).
  EXPECT_NEAR(table_number(html, "inversion", 2), 0.002 / std::sqrt(2.0), 2e-6);
  EXPECT_NEAR(table_number(html, "pf_imc", 3), 0.004, 1e-6);
  EXPECT_NEAR(table_number(html, "inversion", 4), 0.15, 1e-12);  // peak applied torque
  EXPECT_EQ(table_number(html, "inversion", 7), 1.0);            // one safety event
  EXPECT_NE(html.find("id=\"summary-table\""), std::string::npos);
  if (!have_browser_driver()) GTEST_SKIP() << "chromium or report/web's npm packages missing";
  // The run table sorts by a column when its header is clicked (RMS error: numbers as numbers).
  const nlohmann::json b = check_in_browser(out, "--sort run-table:2");
  expect_interactive_plots(
      b, {"tip-trajectory", "tracking-error", "tip-deformation", "torque", "joint-angle", "gamma",
          "loop-timing", "loop-timing-histogram", "safety-events"});
  ASSERT_TRUE(b.contains("sort")) << b.dump();
  const auto numbers = [](const nlohmann::json& cells) {
    std::vector<double> v;
    for (const auto& c : cells) v.push_back(std::stod(c.get<std::string>()));
    return v;
  };
  const std::vector<double> asc = numbers(b["sort"]["first"]);
  const std::vector<double> desc = numbers(b["sort"]["second"]);
  ASSERT_EQ(asc.size(), 2u);
  EXPECT_TRUE(std::is_sorted(asc.begin(), asc.end()));
  EXPECT_TRUE(std::is_sorted(desc.rbegin(), desc.rend()));
  const PixelStats px = screenshot_stats(out, dir);
  EXPECT_GT(px.non_white, px.width * px.height / 50);
}

// A scenario summary's failed rows are highlighted, in the static report as well.
TEST(ReportRun, HighlightsFailedScenarioRows) {
  TempDir dir;
  write_run_log(dir.file("inversion.csv"), 0.002, false);
  std::ofstream(dir.file("summary.csv")) << "controller,scenario,rms_error_m,pass\n"
                                            "inversion,nominal,0.0014,pass\n"
                                            "inversion,payload,0.031,fail\n";
  for (const char* mode : {"", " --static"}) {
    const std::string out = dir.file("run.html");
    const auto r = run_flexid("report run " + dir.file("inversion.csv") + " --summary " +
                              dir.file("summary.csv") + mode + " --force --out " + out);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const std::string html = slurp(out);
    EXPECT_NE(html.find("<tr class=\"failed\"><td>inversion</td><td>payload</td>"),
              std::string::npos)
        << mode;
    EXPECT_EQ(html.find("<tr class=\"failed\"><td>inversion</td><td>nominal</td>"),
              std::string::npos)
        << mode;
  }
}

// Plots of data no run has are left out, not drawn empty; a latency beyond the sample period is
// marked late and the timing histogram counts every sample.
TEST(ReportRun, LeavesOutPlotsOfAbsentDataAndMarksLateSamples) {
  TempDir dir;
  const std::vector<std::string> names = {"time_s", "torque_Nm", "joint_angle_rad", "tip_m",
                                          "ctrl_latency_s"};
  const int n = 400;
  Eigen::MatrixXd d(n, names.size());
  for (int k = 0; k < n; ++k) {
    d.row(k) << k * 1e-3, 0.01, 0.001 * k, 0.002 * k, (k % 100 == 7 ? 1.4e-3 : 60e-6);
  }
  ds::LogMetadata meta;
  meta.sample_period_s = 1e-3;
  ds::write_log(dir.file("plain.csv"), ds::Dataset(names, d, 1e-3), meta);
  const std::string out = dir.file("run.html");
  const auto r = run_flexid("report run " + dir.file("plain.csv") + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string html = slurp(out);
  for (const char* absent : {"id=\"gamma\"", "id=\"safety-events\"", "id=\"safety-table\""}) {
    EXPECT_EQ(html.find(absent), std::string::npos) << absent;
  }
  EXPECT_NE(html.find("No run logs the path variable"), std::string::npos);
  EXPECT_NE(html.find("No safety-event columns"), std::string::npos);
  EXPECT_NE(html.find("id=\"loop-timing-histogram\""), std::string::npos);
  EXPECT_NE(html.find("ctrl_latency_s late"), std::string::npos);
  EXPECT_NE(html.find("class=\"table-wrap\""), std::string::npos);
}

// A rig log as the udp backend writes it: a sensor-to-command latency column, two samples
// skipped where packets were superseded (a 3-period step in time_s), the timing statistics in
// the sidecar.
TEST(ReportRun, RigLogWithSkippedSamplesShowsItsLatencyAndDeadlineMisses) {
  TempDir dir;
  const std::vector<std::string> names = {"time_s", "torque_Nm", "joint_angle_rad", "tip_m",
                                          "ctrl_latency_s"};
  const int n = 500;
  Eigen::MatrixXd d(n, names.size());
  for (int k = 0; k < n; ++k) {
    const double t = (k < 200 ? k : k + 2) * 1e-3;
    d.row(k) << t, 0.01, 0.001 * t, 0.002 * t, (k == 300 ? 850e-6 : 70e-6);
  }
  ds::LogMetadata meta;
  meta.sample_period_s = 1e-3;
  meta.source = "rig";
  meta.extra["rig_timing_deadline_misses"] = "4";
  ds::write_log(dir.file("udp.csv"), ds::Dataset(names, d, 1e-3), meta);
  const std::string out = dir.file("run.html");
  const auto r = run_flexid("report run " + dir.file("udp.csv") + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string html = slurp(out);
  EXPECT_NEAR(table_number(html, "udp", 5), 0.85, 1e-9);  // max latency [ms]
  EXPECT_EQ(table_number(html, "udp", 6), 4.0);           // deadline misses
  EXPECT_NE(html.find("2 samples missing"), std::string::npos);
}

}  // namespace
