#include "flexid/report/html.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "flexid/datasets/json_text.hpp"
#include "flexid/datasets/sha256.hpp"
#include "flexid/report/web_assets.hpp"
#include "flexid/version.hpp"

namespace flexid::report {
namespace web {
// report/CMakeLists.txt embeds these (cmake/embed_files.cmake).
extern const unsigned char kUplotJs[], kUplotCss[], kUplotPackageJson[], kReportJs[], kLiveJs[];
extern const std::size_t kUplotJsSize, kUplotCssSize, kUplotPackageJsonSize, kReportJsSize,
    kLiveJsSize;

namespace {
std::string_view view(const unsigned char* bytes, std::size_t size) {
  return {reinterpret_cast<const char*>(bytes), size};
}
}  // namespace

std::string_view uplot_js() { return view(kUplotJs, kUplotJsSize); }
std::string_view uplot_css() { return view(kUplotCss, kUplotCssSize); }
std::string_view report_js() { return view(kReportJs, kReportJsSize); }
std::string_view live_js() { return view(kLiveJs, kLiveJsSize); }
}  // namespace web

namespace {

namespace fs = std::filesystem;

// A private directory for gnuplot's input and output, removed on scope exit.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "flexid-plot-XXXXXX").string();
    if (mkdtemp(tmpl.data()) == nullptr) {
      throw std::runtime_error("cannot create a temporary directory for gnuplot in " +
                               fs::temp_directory_path().string());
    }
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::string read_whole_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  if (!f) throw std::runtime_error(p.string() + ": cannot read");
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

// gnuplot single-quoted string: only the quote itself needs doubling.
std::string gp_quote(std::string_view s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "''";
    else if (c == '\n')
      out += ' ';
    else
      out += c;
  }
  return out + "'";
}

std::string gp_number(double v) {
  std::ostringstream os;
  os << std::setprecision(17) << v;
  return os.str();
}

std::string rgb(std::uint32_t c) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "#%06x", static_cast<unsigned>(c & 0xffffff));
  return buf;
}

bool valid_id(std::string_view id) {
  if (id.empty()) return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-';
  });
}

void replace_all(std::string& s, std::string_view from, std::string_view to) {
  for (std::size_t pos = 0; (pos = s.find(from, pos)) != std::string::npos; pos += to.size()) {
    s.replace(pos, from.size(), to);
  }
}

bool looks_numeric(const std::string& s) {
  if (s.empty()) return false;
  char* end = nullptr;
  std::strtod(s.c_str(), &end);
  return end != s.c_str() && (*end == '\0' || *end == ' ' || *end == '%');
}

void check_plot(const Plot& plot) {
  if (!valid_id(plot.id)) {
    throw std::invalid_argument("plot id '" + plot.id + "': expected [a-z0-9-]+");
  }
  for (const Series& s : plot.series) {
    if (s.x.size() != s.y.size()) {
      throw std::invalid_argument("plot " + plot.id + ", series '" + s.label + "': x has " +
                                  std::to_string(s.x.size()) + " values, y " +
                                  std::to_string(s.y.size()));
    }
  }
}

const char* style_name(SeriesStyle s) {
  switch (s) {
    case SeriesStyle::kPoints:
      return "points";
    case SeriesStyle::kImpulses:
      return "impulses";
    case SeriesStyle::kSteps:
      return "steps";
    case SeriesStyle::kLine:
      break;
  }
  return "line";
}

}  // namespace

std::string plot_json(const Plot& plot) {
  check_plot(plot);
  // Runs of a run report share their time vector: each distinct vector is written once.
  std::vector<const std::vector<double>*> columns;
  const auto column_of = [&](const std::vector<double>& v) {
    for (std::size_t i = 0; i < columns.size(); ++i) {
      if (columns[i] == &v || *columns[i] == v) return i;
    }
    columns.push_back(&v);
    return columns.size() - 1;
  };
  std::vector<std::pair<std::size_t, std::size_t>> xy;
  std::size_t values = 0;
  for (const Series& s : plot.series) {
    const std::size_t x = column_of(s.x);  // x first: the order is part of the format
    xy.emplace_back(x, column_of(s.y));
    values += 2 * s.x.size();
  }
  std::string out;
  out.reserve(256 + 12 * values);
  const auto key = [&](const char* k) {
    out += out.back() == '{' ? "\"" : ",\"";
    out += k;
    out += "\":";
  };
  const auto flag = [&](const char* k, bool b) {
    key(k);
    out += b ? "true" : "false";
  };
  const auto numbers = [&](const std::vector<double>& v) {
    out += '[';
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (i) out += ',';
      datasets::append_json_number(out, v[i]);
    }
    out += ']';
  };
  out += '{';
  key("id");
  datasets::append_json_string(out, plot.id);
  key("title");
  datasets::append_json_string(out, plot.title);
  key("x_label");
  datasets::append_json_string(out, plot.x_label);
  key("y_label");
  datasets::append_json_string(out, plot.y_label);
  flag("log_x", plot.log_x);
  flag("log_y", plot.log_y);
  flag("equal_axes", plot.equal_axes);
  flag("unit_circle", plot.unit_circle);
  flag("xy_plane", plot.xy_plane || plot.equal_axes);
  key("hlines");
  numbers(plot.horizontal_lines);
  key("hlines_label");
  datasets::append_json_string(out, plot.horizontal_lines_label);
  key("vlines");
  numbers(plot.vertical_lines);
  key("height");
  out += std::to_string(plot.height_px);
  key("series");
  out += '[';
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    const Series& s = plot.series[i];
    out += i ? ",{" : "{";
    key("label");
    datasets::append_json_string(out, s.label);
    key("style");
    datasets::append_json_string(out, style_name(s.style));
    key("marker");
    out += std::to_string(s.marker);
    key("color");
    if (s.color == 0) {
      out += "null";
    } else {
      char buf[16];
      std::snprintf(buf, sizeof buf, "\"#%06x\"", static_cast<unsigned>(s.color & 0xffffffu));
      out += buf;
    }
    flag("dashed", s.dashed);
    key("x");
    out += std::to_string(xy[i].first);
    key("y");
    out += std::to_string(xy[i].second);
    out += '}';
  }
  out += ']';
  key("columns");
  out += '[';
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (i) out += ',';
    numbers(*columns[i]);
  }
  out += "]}";
  return out;
}

std::string uplot_version() {
  const std::string package(web::view(web::kUplotPackageJson, web::kUplotPackageJsonSize));
  const std::size_t key = package.find("\"version\"");
  const std::size_t q1 = package.find('"', package.find(':', key) + 1);
  const std::size_t q2 = package.find('"', q1 + 1);
  if (key == std::string::npos || q1 == std::string::npos || q2 == std::string::npos) return "?";
  return package.substr(q1 + 1, q2 - q1 - 1);
}

void decimate_min_max(std::vector<double>& x, std::vector<double>& y, int max_points) {
  const std::size_t n = x.size();
  if (max_points < 3 || n <= static_cast<std::size_t>(max_points)) return;
  const std::size_t buckets = static_cast<std::size_t>(max_points) / 3;
  const std::size_t per = (n + buckets - 1) / buckets;
  std::vector<double> xo, yo;
  xo.reserve(3 * buckets);
  yo.reserve(3 * buckets);
  for (std::size_t b0 = 0; b0 < n; b0 += per) {
    const std::size_t b1 = std::min(n, b0 + per);
    std::size_t imin = b0, imax = b0;
    for (std::size_t i = b0; i < b1; ++i) {
      if (!std::isfinite(y[i])) continue;
      if (!std::isfinite(y[imin]) || y[i] < y[imin]) imin = i;
      if (!std::isfinite(y[imax]) || y[i] > y[imax]) imax = i;
    }
    std::array<std::size_t, 3> keep = {b0, imin, imax};
    std::sort(keep.begin(), keep.end());
    for (std::size_t k = 0; k < 3; ++k) {
      if (k > 0 && keep[k] == keep[k - 1]) continue;
      xo.push_back(x[keep[k]]);
      yo.push_back(y[keep[k]]);
    }
  }
  x = std::move(xo);
  y = std::move(yo);
}

std::string render_svg(const Plot& plot) {
  check_plot(plot);
  TempDir dir;
  std::ostringstream gp;
  const fs::path svg_path = dir.path() / "plot.svg";
  gp << "set terminal svg size " << plot.width_px << "," << plot.height_px
     << " dynamic noenhanced font 'sans,13' background '#ffffff'\n";
  gp << "set output " << gp_quote(svg_path.string()) << "\n";
  gp << "set encoding utf8\nset termoption noenhanced\n";
  gp << "set title " << gp_quote(plot.title) << "\n";
  gp << "set xlabel " << gp_quote(plot.x_label) << "\n";
  gp << "set ylabel " << gp_quote(plot.y_label) << "\n";
  // The legend below the plot, entries side by side: at the right it took ~40 % of the width.
  gp << "set grid lc rgb '#dddddd'\nset key below box\n";
  gp << "set border lc rgb '#444444'\nset tics nomirror\n";
  if (plot.log_x) gp << "set logscale x\nset format x '%g'\n";
  if (plot.log_y) gp << "set logscale y\n";
  if (plot.equal_axes) gp << "set size ratio -1\n";
  if (plot.unit_circle) {
    gp << "set object 1 circle at first 0,0 radius first 1 fs empty border lc rgb '#999999' "
          "dt 2 back\n";
  }
  int arrow = 1;
  for (double xv : plot.vertical_lines) {
    gp << "set arrow " << arrow++ << " from " << gp_number(xv) << ", graph 0 to " << gp_number(xv)
       << ", graph 1 nohead dt 3 lc rgb '#777777'\n";
  }

  std::vector<std::string> clauses;
  int file_index = 0;
  bool any_point = false;
  for (const Series& s : plot.series) {
    std::vector<double> x = s.x, y = s.y;
    decimate_min_max(x, y, plot.max_points_per_series);
    const fs::path data = dir.path() / ("s" + std::to_string(file_index++) + ".dat");
    std::ofstream f(data);
    f << std::setprecision(10);
    bool wrote = false;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const bool ok = std::isfinite(x[i]) && std::isfinite(y[i]) && (!plot.log_x || x[i] > 0) &&
                      (!plot.log_y || y[i] > 0);
      if (ok) {
        f << x[i] << ' ' << y[i] << '\n';
        wrote = true;
      } else {
        f << '\n';  // a blank line breaks the line: a gap, not a jump
      }
    }
    f.close();
    if (!f) {
      throw std::runtime_error("plot " + plot.id + ": cannot write gnuplot data in " +
                               dir.path().string() + ": " + std::strerror(errno));
    }
    if (!wrote) continue;  // gnuplot refuses a data file without a point
    any_point = true;
    std::ostringstream c;
    c << gp_quote(data.string()) << " using 1:2 ";
    switch (s.style) {
      case SeriesStyle::kLine:
        c << "with lines lw 1.5";
        break;
      case SeriesStyle::kPoints:
        c << "with points pt " << s.marker << " ps 1.4 lw 1.5";
        break;
      case SeriesStyle::kImpulses:
        c << "with impulses lw 2";
        break;
      case SeriesStyle::kSteps:
        c << "with steps lw 1.5";
        break;
    }
    if (s.color != 0) c << " lc rgb '" << rgb(s.color) << "'";
    if (s.dashed) c << " dt 2";
    c << (s.label.empty() ? " notitle" : " title " + gp_quote(s.label));
    clauses.push_back(c.str());
  }
  for (std::size_t i = 0; i < plot.horizontal_lines.size(); ++i) {
    std::ostringstream c;
    c << gp_number(plot.horizontal_lines[i]) << " with lines dt 2 lw 1.2 lc rgb '#cc3311' ";
    c << (i == 0 && !plot.horizontal_lines_label.empty()
              ? "title " + gp_quote(plot.horizontal_lines_label)
              : std::string("notitle"));
    clauses.push_back(c.str());
  }
  if (!any_point) {
    gp << "set label 1 'no data' at graph 0.5, graph 0.5 center\n"
          "set xrange [0:1]\nset yrange [0:1]\n";
    clauses.push_back("-1 notitle");
  }
  gp << "plot ";
  for (std::size_t i = 0; i < clauses.size(); ++i) gp << (i ? ", \\\n  " : "") << clauses[i];
  gp << "\nunset output\n";

  const fs::path script = dir.path() / "plot.gp";
  const fs::path err = dir.path() / "gnuplot.err";
  {
    std::ofstream f(script);
    f << gp.str();
    if (!f) {
      throw std::runtime_error("plot " + plot.id + ": cannot write the gnuplot script " +
                               script.string() + ": " + std::strerror(errno));
    }
  }
  const char* env = std::getenv("FLEXID_GNUPLOT");
  const std::string exe = env && *env ? env : "gnuplot";
  const std::string cmd = "'" + exe + "' '" + script.string() + "' 2>'" + err.string() + "'";
  const int rc = std::system(cmd.c_str());
  std::string diagnostics = fs::exists(err) ? read_whole_file(err) : std::string();
  if (rc != 0 || !fs::exists(svg_path)) {
    if (rc != 0 && WIFEXITED(rc) && WEXITSTATUS(rc) == 127) {
      throw std::runtime_error("plot " + plot.id + ": '" + exe +
                               "' not found; install Debian's gnuplot-nox (scripts/setup.sh) "
                               "or set FLEXID_GNUPLOT");
    }
    throw std::runtime_error("plot " + plot.id + ": gnuplot failed (exit " + std::to_string(rc) +
                             "): " + diagnostics);
  }
  std::string svg = read_whole_file(svg_path);
  const std::size_t start = svg.find("<svg");
  if (start == std::string::npos) {
    throw std::runtime_error("plot " + plot.id +
                             ": gnuplot wrote no <svg> element: " + diagnostics);
  }
  svg.erase(0, start);
  // gnuplot uses the same element ids in every file; prefix them so that several inline SVGs
  // in one document do not collide (the <use> references follow).
  const std::string prefix = plot.id + "-";
  replace_all(svg, "id='gp", "id='" + prefix + "gp");
  replace_all(svg, "href='#gp", "href='#" + prefix + "gp");
  replace_all(svg, "id=\"gnuplot_", "id=\"" + prefix + "gnuplot_");
  replace_all(svg, "<svg ", "<svg class=\"gnuplot\" role=\"img\" ");
  return svg;
}

std::string html_escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

InputFile describe_input(const std::string& path) {
  InputFile in;
  in.path = path;
  in.sha256 = datasets::file_sha256(path);
  std::error_code ec;
  in.bytes = fs::file_size(path, ec);
  return in;
}

std::string shell_command_line(const std::vector<std::string>& argv) {
  std::string out;
  for (const std::string& a : argv) {
    if (!out.empty()) out += ' ';
    const bool plain = !a.empty() && std::all_of(a.begin(), a.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) ||
             std::string_view("_./=:,+-@%").find(c) != std::string_view::npos;
    });
    if (plain) {
      out += a;
    } else {
      out += '\'';
      for (char c : a) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
      out += '\'';
    }
  }
  return out;
}

std::string utc_now_iso8601() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string format_number(double v, int digits) {
  if (std::isnan(v)) return "\u2014";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

HtmlReport::HtmlReport(std::string title, PlotRendering rendering)
    : title_(std::move(title)), rendering_(rendering) {}

void HtmlReport::heading(std::string_view text, int level, std::string_view id) {
  level = std::clamp(level, 1, 4);
  body_ += "<h" + std::to_string(level);
  if (!id.empty()) body_ += " id=\"" + html_escape(id) + "\"";
  body_ += ">" + html_escape(text) + "</h" + std::to_string(level) + ">\n";
}

void HtmlReport::paragraph(std::string_view text, std::string_view css_class) {
  body_ += "<p";
  if (!css_class.empty()) body_ += " class=\"" + html_escape(css_class) + "\"";
  body_ += ">" + html_escape(text) + "</p>\n";
}

void HtmlReport::raw(std::string_view html) { body_ += html; }

std::string HtmlReport::figure(const Plot& plot, std::string_view caption) {
  if (std::find(plot_ids_.begin(), plot_ids_.end(), plot.id) != plot_ids_.end()) {
    throw std::invalid_argument("plot id '" + plot.id + "' used twice in one report");
  }
  std::string html = "<figure class=\"plot\" id=\"" + plot.id + "\" data-series=\"" +
                     std::to_string(plot.series.size()) + "\"";
  if (rendering_ == PlotRendering::kStatic) {
    html += ">\n" + render_svg(plot);
  } else {
    // The script draws into .plot-host; the height is reserved so that the page does not jump.
    html += " data-plot>\n<div class=\"plot-host\" style=\"min-height:" +
            std::to_string(plot.height_px) +
            "px\"></div>\n<script type=\"application/json\" class=\"plot-data\">" +
            plot_json(plot) + "</script>\n";
  }
  plot_ids_.push_back(plot.id);
  if (!caption.empty()) html += "<figcaption>" + html_escape(caption) + "</figcaption>\n";
  return html + "</figure>\n";
}

void HtmlReport::plot(const Plot& p, std::string_view caption) { body_ += figure(p, caption); }

void HtmlReport::plot_row(const std::vector<Plot>& plots) {
  body_ += "<div class=\"plot-row\">\n";
  for (const Plot& p : plots) {
    // Half the page's column each: drawn at half the default width, not scaled down to it
    // (text at 13 px stays 13 px instead of shrinking to 7).
    Plot half = p;
    if (half.width_px == Plot{}.width_px) half.width_px = Plot{}.width_px / 2;
    body_ += figure(half, {});
  }
  body_ += "</div>\n";
}

void HtmlReport::table(const std::vector<std::string>& header,
                       const std::vector<std::vector<std::string>>& rows, std::string_view id,
                       std::string_view caption, bool sortable) {
  // Wide tables (a scenario summary has a dozen columns) scroll inside their box instead of
  // pushing the page sideways; printed, they wrap.
  body_ += "<div class=\"table-wrap\"><table";
  if (!id.empty()) body_ += " id=\"" + html_escape(id) + "\"";
  if (sortable && rendering_ == PlotRendering::kInteractive) body_ += " class=\"sortable\"";
  body_ += ">\n";
  if (!caption.empty()) body_ += "<caption>" + html_escape(caption) + "</caption>\n";
  body_ += "<thead><tr>";
  for (const auto& h : header) body_ += "<th>" + html_escape(h) + "</th>";
  body_ += "</tr></thead>\n<tbody>\n";
  for (const auto& row : rows) {
    const bool failed = std::find(row.begin(), row.end(), "fail") != row.end();
    body_ += failed ? "<tr class=\"failed\">" : "<tr>";
    for (const auto& cell : row) {
      if (cell == "pass" || cell == "fail") {
        body_ += "<td class=\"" + cell + "\">";
      } else {
        body_ += looks_numeric(cell) ? "<td class=\"num\">" : "<td>";
      }
      body_ += html_escape(cell) + "</td>";
    }
    body_ += "</tr>\n";
  }
  body_ += "</tbody></table></div>\n";
}

void HtmlReport::warnings(const std::vector<std::string>& items, std::string_view id) {
  body_ += "<ul class=\"warnings\"";
  if (!id.empty()) body_ += " id=\"" + html_escape(id) + "\"";
  body_ += ">\n";
  if (items.empty()) body_ += "<li class=\"none\">No warnings.</li>\n";
  for (const auto& w : items) body_ += "<li class=\"warning\">" + html_escape(w) + "</li>\n";
  body_ += "</ul>\n";
}

void HtmlReport::provenance(const Provenance& p) {
  body_ += "<section id=\"provenance\">\n<h2>How this report was made</h2>\n<dl>\n";
  body_ += "<dt>Command</dt><dd><code id=\"command\">" + html_escape(p.command) + "</code></dd>\n";
  body_ += "<dt>flexid version</dt><dd id=\"flexid-version\">" + html_escape(p.flexid_version) +
           "</dd>\n";
  body_ += "<dt>Created (UTC)</dt><dd id=\"created\">" + html_escape(p.created_utc) + "</dd>\n";
  body_ +=
      "</dl>\n<table id=\"inputs\"><thead><tr><th>Input file</th><th>Bytes</th>"
      "<th>SHA-256</th></tr></thead><tbody>\n";
  for (const auto& in : p.inputs) {
    body_ += "<tr class=\"input\"><td class=\"path\">" + html_escape(in.path) +
             "</td><td class=\"num\">" + std::to_string(in.bytes) +
             "</td><td class=\"sha256\"><code>" + in.sha256 + "</code></td></tr>\n";
  }
  body_ += "</tbody></table>\n</section>\n";
}

std::string HtmlReport::str() const {
  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
      "<meta name=\"generator\" content=\"flexid " FLEXID_VERSION "\">\n<title>" +
      html_escape(title_) +
      "</title>\n<style>\n"
      "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:1.5em auto;"
      "max-width:1200px;padding:0 1em;color:#222;background:#fff}\n"
      "h1{font-size:1.6em}h2{font-size:1.3em;border-bottom:1px solid #ccc;margin-top:1.6em}\n"
      "figure.plot{margin:0.8em 0}figure.plot svg{width:100%;height:auto;display:block}\n"
      ".plot-row{display:flex;flex-wrap:wrap;gap:1em}.plot-row figure.plot{flex:1 1 480px;"
      "margin:0}\n"
      "table{border-collapse:collapse;margin:0.6em 0;font-size:0.92em}"
      "th,td{border:1px solid #ccc;padding:0.25em 0.6em}th{background:#f3f3f3}"
      "td.num{text-align:right;font-variant-numeric:tabular-nums}\n"
      "caption{text-align:left;font-weight:600;padding:0.3em 0}\n"
      "ul.warnings li.warning{color:#8a4b00}ul.warnings li.none{color:#3a7a3a}\n"
      "td.pass{color:#1d6b1d;font-weight:600}td.fail{color:#b00020;font-weight:600}\n"
      "code{font-size:0.9em;word-break:break-all}figcaption{font-size:0.9em;color:#555}\n"
      ".table-wrap{overflow-x:auto;max-width:100%}\n"
      "@media print{body{max-width:none;margin:0}.table-wrap{overflow:visible}"
      "table{font-size:0.8em}td,th{word-break:break-word}figure.plot{break-inside:avoid}"
      ".plot-row figure.plot{flex:1 1 45%}}\n"
      "tr.failed td{background:#fdecee}\n";
  if (rendering_ == PlotRendering::kStatic) {
    html += "</style>\n</head>\n<body>\n<h1>" + html_escape(title_) + "</h1>\n";
    return html + body_ + "</body>\n</html>\n";
  }
  // Interactive: uPlot's stylesheet and script, then flexid's (report/web/flexid-report.js),
  // inlined so that the file opens offline; each plot's data is in its figure.
  html +=
      ".plot-row figure.plot{min-width:0}.plot-host{width:100%}"
      ".uplot{font-family:inherit}.u-title{font-size:15px!important;font-weight:600}"
      ".u-legend{font-size:13px!important}.u-legend .u-marker{width:1.2em;height:0.35em}"
      ".plot-readout{font-size:13px;color:#333;min-height:1.3em;font-variant-numeric:tabular-nums}"
      ".plot-help{font-size:0.85em;color:#666}"
      "table.sortable th{cursor:pointer;user-select:none}"
      "table.sortable th[aria-sort=ascending]::after{content:' \\25B2'}"
      "table.sortable th[aria-sort=descending]::after{content:' \\25BC'}\n";
  html += web::uplot_css();
  html += "\n</style>\n</head>\n<body>\n<h1>" + html_escape(title_) + "</h1>\n";
  if (!plot_ids_.empty()) {
    html +=
        "<p class=\"plot-help\">Plots: drag to zoom, mouse wheel to zoom about the cursor, "
        "shift-drag to pan, double-click to reset; click a legend entry to hide or show its "
        "series.</p>\n";
  }
  html += body_;
  html += "<script>\n";
  html += web::uplot_js();
  html += "\n</script>\n<script>\n";
  html += web::report_js();
  html += "\n</script>\n</body>\n</html>\n";
  return html;
}

}  // namespace flexid::report
