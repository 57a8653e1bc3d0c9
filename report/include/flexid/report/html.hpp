#pragma once
// Self-contained HTML reports (docs/reports.md). Every plot is a <figure class="plot" id="...">:
// interactive by default (its data as JSON, drawn by uPlot, which is inlined with flexid's
// report script: zoom, pan, hover read-out, legend toggling), or, for a static report, an inline
// <svg> rendered by gnuplot's SVG terminal. Either way a report is one file that opens offline
// and can be checked from its DOM.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace flexid::report {

enum class SeriesStyle {
  kLine,
  kPoints,    ///< Markers only (pole-zero maps: see marker).
  kImpulses,  ///< Stems from 0 (correlation functions).
  kSteps,     ///< Staircase (sampled/held signals, events).
};

struct Series {
  std::string label;
  std::vector<double> x, y;  ///< Same length; non-finite values become gaps.
  SeriesStyle style = SeriesStyle::kLine;
  /// gnuplot point type for kPoints: 1 '+', 2 'x', 6 'o' (open circle), 7 filled circle.
  int marker = 2;
  /// 0: gnuplot's colour cycle; otherwise 0xRRGGBB.
  std::uint32_t color = 0;
  bool dashed = false;
};

struct Plot {
  std::string id;  ///< DOM id of the figure; unique within a report ([a-z0-9-]).
  std::string title;
  std::string x_label, y_label;
  std::vector<Series> series;
  bool log_x = false;
  bool log_y = false;
  /// Same scale on both axes (pole-zero maps) and the unit circle drawn (discrete-time maps).
  bool equal_axes = false;
  bool unit_circle = false;
  /// Series are sets of points in a plane (pole-zero maps), not functions of x: the
  /// interactive plot zooms in x and y and reads out the nearest point instead of the values
  /// at the cursor's x. Implied by equal_axes.
  bool xy_plane = false;
  /// Horizontal reference lines drawn dashed (e.g. the +-99 % bound) with one legend entry.
  std::vector<double> horizontal_lines;
  std::string horizontal_lines_label;
  /// Vertical reference lines (e.g. tf, the start of a disturbance window).
  std::vector<double> vertical_lines;
  /// The SVG's own size: at the page's 1200 px column a full-width plot is drawn at about its
  /// own scale, so its 13 px text stays 12 px or more at 1280-1920 px windows (plot_row draws
  /// its plots at half this width for the same reason).
  int width_px = 1160, height_px = 420;
  /// Series longer than this are reduced by min/max decimation (peaks are kept).
  int max_points_per_series = 4000;
};

/// How a report draws its plots.
enum class PlotRendering {
  kInteractive,  ///< uPlot on a canvas from the embedded data (full resolution); the default.
  kStatic,       ///< gnuplot SVG, no script at all (`--static`): prints and archives as drawn.
};

/// The plot as the JSON object the interactive report's script reads (docs/reports.md, "Plot
/// data"): identical x or y vectors are stored once in "columns", non-finite values are null,
/// numbers keep 9 significant digits, and "</" never appears (the object is inlined in a
/// <script>). Throws std::invalid_argument as render_svg does.
std::string plot_json(const Plot& plot);

/// The uPlot version inlined into interactive reports (from its npm package).
std::string uplot_version();

/// Renders the plot with gnuplot (`gnuplot` on PATH, or $FLEXID_GNUPLOT) and returns the SVG
/// element (no XML prolog), its element ids prefixed with the plot id so that several plots
/// can live in one document. Throws std::runtime_error naming the plot when gnuplot is missing
/// or fails (with its diagnostics), std::invalid_argument for a series with x/y of different
/// lengths or a plot without an id.
std::string render_svg(const Plot& plot);

/// Reduces (x, y) to at most max_points by keeping, per bucket of consecutive samples, the
/// first, minimum and maximum sample (in their original order).
void decimate_min_max(std::vector<double>& x, std::vector<double>& y, int max_points);

std::string html_escape(std::string_view text);

struct InputFile {
  std::string path;
  std::uintmax_t bytes = 0;
  std::string sha256;
};
InputFile describe_input(const std::string& path);

/// How a report was made: shown in its last section and readable by tools from the DOM
/// (<section id="provenance">, one <tr class="input"> per input file).
struct Provenance {
  std::string command;  ///< The command line, quoted so that it can be pasted into a shell.
  std::string flexid_version;
  std::string created_utc;  ///< ISO 8601.
  std::vector<InputFile> inputs;
};
/// The command line argv[0..argc) quoted for a POSIX shell.
std::string shell_command_line(const std::vector<std::string>& argv);
std::string utc_now_iso8601();

/// Builds one HTML document; sections are appended in order.
class HtmlReport {
 public:
  explicit HtmlReport(std::string title, PlotRendering rendering = PlotRendering::kInteractive);

  void heading(std::string_view text, int level = 2, std::string_view id = {});
  void paragraph(std::string_view text, std::string_view css_class = {});
  /// Inline pre-escaped HTML (for callers that build small fragments themselves).
  void raw(std::string_view html);
  /// Adds the plot as <figure class="plot" id=plot.id> with a caption: its data for the
  /// interactive script (plot_json), or its SVG (render_svg) in a static report.
  void plot(const Plot& plot, std::string_view caption = {});
  /// Several plots next to each other (wrapping on narrow screens).
  void plot_row(const std::vector<Plot>& plots);
  /// A table; cells are escaped. Numeric-looking cells are right-aligned; "pass"/"fail" cells
  /// are coloured and a row with a "fail" is highlighted. A sortable table (interactive
  /// reports) sorts by a column when its header is clicked (numbers as numbers).
  void table(const std::vector<std::string>& header,
             const std::vector<std::vector<std::string>>& rows, std::string_view id = {},
             std::string_view caption = {}, bool sortable = false);
  /// A list of warnings (class "warning"); "No warnings." when empty.
  void warnings(const std::vector<std::string>& items, std::string_view id = {});
  void provenance(const Provenance& p);

  /// Ids of the plots added so far (tests and the caller's summary).
  const std::vector<std::string>& plot_ids() const { return plot_ids_; }
  std::string str() const;

 private:
  std::string title_;
  PlotRendering rendering_;
  std::string body_;
  std::vector<std::string> plot_ids_;
  std::string figure(const Plot& plot, std::string_view caption);
};

/// Formats a number for a table: %.*g with the given significant digits, "—" for NaN.
std::string format_number(double v, int digits = 5);

}  // namespace flexid::report
