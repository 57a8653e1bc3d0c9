#include "flexid/datasets/yaml_io.hpp"

#include <algorithm>
#include <cmath>
#include <cctype>
#include <set>
#include <type_traits>
#include <variant>
#include <stdexcept>

#include "file_util.hpp"

namespace flexid::datasets {
namespace {

bool valid_key(std::string_view key) {
  if (key.empty()) return false;
  const auto alpha = [](char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_'; };
  if (!alpha(key[0])) return false;
  return std::all_of(key.begin(), key.end(), [&](char c) { return alpha(c) || (c >= '0' && c <= '9'); });
}

std::string describe_type(const cv::FileNode& n) {
  if (n.empty() || n.isNone()) return "nothing";
  if (n.isInt()) return "an integer";
  if (n.isReal()) return "a number";
  if (n.isString()) return "text '" + static_cast<std::string>(n) + "'";
  if (n.isSeq()) return "a sequence";
  if (n.isMap()) return "a map";
  return "an unknown node";
}

bool is_number_node(const cv::FileNode& n) { return n.isInt() || n.isReal(); }

}  // namespace

// ---------------------------------------------------------------------------------------------

// The writer records the document and emits it on demand in the format the file name asks for
// (YAML, or JSON for *.json): cv::FileStorage fixes its format when it is opened.
struct YamlWriter::Impl {
  struct BeginMap {};
  struct EndMap {};
  using Value = std::variant<double, int, std::string, Eigen::MatrixXd, std::vector<double>,
                             std::vector<std::string>, BeginMap, EndMap>;
  std::vector<std::pair<std::string, Value>> ops;
  std::vector<std::set<std::string>> keys_per_level{1};
  std::vector<std::string> open_maps;

  void key(std::string_view k) {
    if (!valid_key(k)) {
      throw std::invalid_argument("YamlWriter: key '" + std::string(k) +
                                  "' is not an identifier ([A-Za-z_][A-Za-z0-9_]*)");
    }
    if (!keys_per_level.back().insert(std::string(k)).second) {
      throw std::invalid_argument("YamlWriter: duplicate key '" + std::string(k) + "'");
    }
  }
  void add(std::string_view k, Value v) {
    key(k);
    ops.emplace_back(std::string(k), std::move(v));
  }

  std::string emit(DocumentFormat format) const {
    if (!open_maps.empty()) {
      throw std::logic_error("YamlWriter: map '" + open_maps.back() + "' is still open");
    }
    const bool json = format == DocumentFormat::kJson;
    cv::FileStorage fs(json ? "document.json" : "document.yml",
                       cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    for (const auto& [k, v] : ops) {
      if (std::holds_alternative<EndMap>(v)) {
        fs << "}";
        continue;
      }
      fs << k;
      std::visit(
          [&](const auto& x) {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_same_v<T, BeginMap>) {
              fs << "{";
            } else if constexpr (std::is_same_v<T, EndMap>) {
            } else if constexpr (std::is_same_v<T, Eigen::MatrixXd>) {
              // Rows as flow sequences: plain numbers for PyYAML, cv2, JSON readers (OpenCV's
              // !!opencv-matrix tag is unknown to them).
              fs << "[";
              for (Eigen::Index i = 0; i < x.rows(); ++i) {
                fs << "[:";
                for (Eigen::Index j = 0; j < x.cols(); ++j) fs << x(i, j);
                fs << "]";
              }
              fs << "]";
            } else if constexpr (std::is_same_v<T, std::vector<double>> ||
                                 std::is_same_v<T, std::vector<std::string>>) {
              fs << "[";
              for (const auto& e : x) fs << e;
              fs << "]";
            } else {
              fs << x;
            }
          },
          v);
    }
    std::string s = fs.releaseAndGetString();
    // OpenCV writes "%YAML:1.0", which PyYAML rejects; "%YAML 1.1" is standard, and both PyYAML
    // and cv::FileStorage (which only looks for "%YAML") accept it.
    if (s.rfind("%YAML", 0) == 0) s = "%YAML 1.1" + s.substr(s.find('\n'));
    // OpenCV escapes ' as \' inside double quotes, which neither YAML nor JSON allows (PyYAML
    // rejects it); an apostrophe needs no escape there. JSON has no infinity: 1.0e+999 reads as
    // one in JSON parsers (Python, JavaScript), PyYAML and cv::FileStorage alike.
    std::string clean;
    clean.reserve(s.size());
    bool in_string = false;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (s[i] == '\\' && i + 1 < s.size()) {
        if (s[i + 1] == '\'') {
          clean += '\'';
          ++i;
          continue;
        }
        clean += s[i];
        clean += s[++i];
        continue;
      }
      if (s[i] == '"') in_string = !in_string;
      if (json && !in_string && s.compare(i, 4, ".Inf") == 0) {
        clean += "1.0e+999";
        i += 3;
        continue;
      }
      clean += s[i];
    }
    return clean;
  }
};

namespace {
void check_not_nan(std::string_view key, double v, const char* what) {
  // +-inf has a YAML spelling (.Inf) that every reader here reads back; NaN has none that both
  // PyYAML (.nan) and OpenCV (.Nan) accept, so it is refused instead of written as a lie.
  if (std::isnan(v)) {
    throw std::invalid_argument("YamlWriter: " + std::string(what) + " '" + std::string(key) +
                                "' holds NaN");
  }
}
}  // namespace

YamlWriter::YamlWriter() : impl_(std::make_unique<Impl>()) {}
YamlWriter::~YamlWriter() = default;
YamlWriter::YamlWriter(YamlWriter&&) noexcept = default;
YamlWriter& YamlWriter::operator=(YamlWriter&&) noexcept = default;

void YamlWriter::write(std::string_view key, double value) {
  check_not_nan(key, value, "value of");
  impl_->add(key, value);
}
void YamlWriter::write(std::string_view key, int value) { impl_->add(key, value); }
void YamlWriter::write(std::string_view key, const std::string& value) {
  impl_->add(key, value);
}
void YamlWriter::write(std::string_view key, const Eigen::MatrixXd& value) {
  for (Eigen::Index i = 0; i < value.size(); ++i) check_not_nan(key, value(i), "matrix");
  impl_->add(key, value);
}
void YamlWriter::write(std::string_view key, const std::vector<double>& value) {
  for (double v : value) check_not_nan(key, v, "sequence");
  impl_->add(key, value);
}
void YamlWriter::write(std::string_view key, const std::vector<std::string>& value) {
  impl_->add(key, value);
}
void YamlWriter::begin_map(std::string_view key) {
  impl_->add(key, Impl::BeginMap{});
  impl_->keys_per_level.emplace_back();
  impl_->open_maps.emplace_back(key);
}
void YamlWriter::end_map() {
  if (impl_->open_maps.empty()) throw std::logic_error("YamlWriter: end_map() without begin_map()");
  impl_->ops.emplace_back(impl_->open_maps.back(), Impl::EndMap{});
  impl_->open_maps.pop_back();
  impl_->keys_per_level.pop_back();
}

std::string YamlWriter::str(DocumentFormat format) const { return impl_->emit(format); }

void YamlWriter::save(const std::string& path, bool overwrite) const {
  detail::write_file_atomically(path, str(format_for_path(path)), overwrite);
}

DocumentFormat format_for_path(const std::string& path) {
  const auto ends_with = [&](std::string_view suffix) {
    if (path.size() < suffix.size()) return false;
    for (std::size_t i = 0; i < suffix.size(); ++i) {
      const char c = path[path.size() - suffix.size() + i];
      if (std::tolower(static_cast<unsigned char>(c)) != suffix[i]) return false;
    }
    return true;
  };
  return ends_with(".json") ? DocumentFormat::kJson : DocumentFormat::kYaml;
}

// ---------------------------------------------------------------------------------------------

struct YamlReader::Impl {
  std::shared_ptr<cv::FileStorage> fs;
  cv::FileNode node;
  std::string file;
  std::string prefix;  // "model." for a child, "" at top level

  std::string where(std::string_view key) const {
    std::string p = prefix + std::string(key);
    if (!p.empty() && p.back() == '.') p.pop_back();
    return p.empty() ? file : file + ": " + p;
  }
  std::vector<std::string> keys() const {
    std::vector<std::string> out;
    for (auto it = node.begin(); it != node.end(); ++it) out.push_back((*it).name());
    return out;
  }
  cv::FileNode get(std::string_view key) const {
    cv::FileNode n = node[std::string(key)];
    if (n.empty() || n.isNone()) {
      std::string msg = where(key) + ": missing key '" + std::string(key) + "'";
      const std::string near = closest_key(key, keys());
      if (!near.empty()) msg += " (closest key present: '" + near + "')";
      throw std::invalid_argument(msg);
    }
    return n;
  }
  [[noreturn]] void wrong(std::string_view key, const std::string& expected,
                          const cv::FileNode& n) const {
    throw std::invalid_argument(where(key) + ": expected " + expected + ", got " +
                                describe_type(n));
  }
};

YamlReader::YamlReader(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}
YamlReader::~YamlReader() = default;
YamlReader::YamlReader(const YamlReader&) = default;
YamlReader& YamlReader::operator=(const YamlReader&) = default;

YamlReader YamlReader::parse(const std::string& text, const std::string& name) {
  auto impl = std::make_shared<Impl>();
  impl->file = name;
  std::string doc = text;
  const std::size_t first = doc.find_first_not_of(" \t\r\n");
  const bool json = first != std::string::npos && doc[first] == '{';
  // cv::FileStorage needs the directive to detect YAML; files from other writers may lack it.
  if (!json && doc.rfind("%YAML", 0) != 0) doc = "%YAML:1.0\n" + doc;
  try {
    impl->fs = std::make_shared<cv::FileStorage>(
        doc, cv::FileStorage::READ | cv::FileStorage::MEMORY |
                 (json ? cv::FileStorage::FORMAT_JSON : cv::FileStorage::FORMAT_YAML));
  } catch (const cv::Exception& e) {
    throw std::invalid_argument(name + ": not a valid YAML document: " + e.msg);
  }
  if (!impl->fs->isOpened()) throw std::invalid_argument(name + ": not a valid YAML document");
  impl->node = impl->fs->root();
  if (!impl->node.isMap()) {
    throw std::invalid_argument(name + ": expected a YAML map of keys at top level, got " +
                                describe_type(impl->node));
  }
  return YamlReader(std::move(impl));
}

YamlReader YamlReader::open(const std::string& path) {
  return parse(detail::read_whole_file(path), path);
}

bool YamlReader::has(std::string_view key) const {
  const cv::FileNode n = impl_->node[std::string(key)];
  return !(n.empty() || n.isNone());
}
std::vector<std::string> YamlReader::keys() const { return impl_->keys(); }
bool YamlReader::is_number(std::string_view key) const {
  return has(key) && is_number_node(impl_->node[std::string(key)]);
}
bool YamlReader::is_text(std::string_view key) const {
  return has(key) && impl_->node[std::string(key)].isString();
}
bool YamlReader::is_map(std::string_view key) const {
  return has(key) && impl_->node[std::string(key)].isMap();
}
bool YamlReader::is_sequence(std::string_view key) const {
  return has(key) && impl_->node[std::string(key)].isSeq();
}
const std::string& YamlReader::file() const { return impl_->file; }
std::string YamlReader::where(std::string_view key) const { return impl_->where(key); }

double YamlReader::number(std::string_view key) const {
  const cv::FileNode n = impl_->get(key);
  if (!is_number_node(n)) impl_->wrong(key, "a number", n);
  return static_cast<double>(n);
}
int YamlReader::integer(std::string_view key) const {
  const cv::FileNode n = impl_->get(key);
  if (n.isInt()) return static_cast<int>(n);
  if (n.isReal()) {
    const double v = static_cast<double>(n);
    if (v == std::floor(v) && std::abs(v) < 2e9) return static_cast<int>(v);
  }
  impl_->wrong(key, "an integer", n);
}
std::string YamlReader::text(std::string_view key) const {
  const cv::FileNode n = impl_->get(key);
  if (!n.isString()) impl_->wrong(key, "text", n);
  return static_cast<std::string>(n);
}
std::vector<double> YamlReader::numbers(std::string_view key) const {
  const cv::FileNode n = impl_->get(key);
  std::vector<double> out;
  if (is_number_node(n)) return {static_cast<double>(n)};  // a one-element sequence written flat
  if (!n.isSeq()) impl_->wrong(key, "a sequence of numbers", n);
  for (auto it = n.begin(); it != n.end(); ++it) {
    if (!is_number_node(*it)) {
      impl_->wrong(std::string(key) + "[" + std::to_string(out.size()) + "]", "a number", *it);
    }
    out.push_back(static_cast<double>(*it));
  }
  return out;
}
std::vector<std::string> YamlReader::texts(std::string_view key) const {
  const cv::FileNode n = impl_->get(key);
  std::vector<std::string> out;
  if (n.isString()) return {static_cast<std::string>(n)};
  if (!n.isSeq()) impl_->wrong(key, "a sequence of text", n);
  for (auto it = n.begin(); it != n.end(); ++it) {
    if (!(*it).isString()) {
      impl_->wrong(std::string(key) + "[" + std::to_string(out.size()) + "]", "text", *it);
    }
    out.push_back(static_cast<std::string>(*it));
  }
  return out;
}
Eigen::MatrixXd YamlReader::matrix(std::string_view key) const {
  const cv::FileNode n = impl_->get(key);
  if (n.isMap()) {
    if (n["rows"].empty() || n["cols"].empty() || n["data"].empty()) {
      impl_->wrong(key, "a matrix (an opencv-matrix map with rows, cols, data)", n);
    }
    cv::Mat m;
    try {
      n >> m;
    } catch (const cv::Exception& e) {
      throw std::invalid_argument(impl_->where(key) + ": malformed matrix: " + e.msg);
    }
    const int rows = static_cast<int>(n["rows"]), cols = static_cast<int>(n["cols"]);
    if (m.empty()) return Eigen::MatrixXd::Zero(rows, cols);
    cv::Mat md;
    m.convertTo(md, CV_64F);
    Eigen::MatrixXd out(md.rows, md.cols);
    for (int i = 0; i < md.rows; ++i)
      for (int j = 0; j < md.cols; ++j) out(i, j) = md.at<double>(i, j);
    return out;
  }
  if (is_number_node(n)) return Eigen::MatrixXd::Constant(1, 1, static_cast<double>(n));
  if (!n.isSeq()) impl_->wrong(key, "a matrix", n);
  if (n.size() == 0) return Eigen::MatrixXd(0, 0);
  if (!(*n.begin()).isSeq()) {
    const std::vector<double> v = numbers(key);
    return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
  }
  std::vector<std::vector<double>> rows;
  for (auto it = n.begin(); it != n.end(); ++it) {
    const std::string row_key = std::string(key) + "[" + std::to_string(rows.size()) + "]";
    if (!(*it).isSeq()) impl_->wrong(row_key, "a sequence of numbers (a matrix row)", *it);
    std::vector<double> r;
    for (auto jt = (*it).begin(); jt != (*it).end(); ++jt) {
      if (!is_number_node(*jt)) impl_->wrong(row_key, "numbers only", *jt);
      r.push_back(static_cast<double>(*jt));
    }
    if (!rows.empty() && r.size() != rows[0].size()) {
      throw std::invalid_argument(impl_->where(row_key) + ": expected " +
                                  std::to_string(rows[0].size()) + " columns like row 0, got " +
                                  std::to_string(r.size()));
    }
    rows.push_back(std::move(r));
  }
  Eigen::MatrixXd out(rows.size(), rows[0].size());
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t j = 0; j < rows[i].size(); ++j) out(i, j) = rows[i][j];
  return out;
}
YamlReader YamlReader::child(std::string_view key) const {
  const cv::FileNode n = impl_->get(key);
  if (!n.isMap()) impl_->wrong(key, "a map", n);
  auto impl = std::make_shared<Impl>(*impl_);
  impl->node = n;
  impl->prefix = impl_->prefix + std::string(key) + ".";
  return YamlReader(std::move(impl));
}

// ---------------------------------------------------------------------------------------------

void write_linear_model(YamlWriter& out, const model::LinearModel& m, std::string_view key) {
  if (!key.empty()) out.begin_map(key);
  out.write("states", m.states());
  out.write("inputs", m.inputs());
  out.write("outputs", m.outputs());
  out.write("Ts", m.sample_period_s());
  out.write("A", m.a());
  out.write("B", m.b());
  out.write("C", m.c());
  out.write("D", m.d());
  out.write("state_names", m.state_names);
  out.write("input_names", m.input_names);
  out.write("output_names", m.output_names);
  if (!key.empty()) out.end_map();
}

model::LinearModel read_linear_model(const YamlReader& in, std::string_view key) {
  if (!key.empty()) return read_linear_model(in.child(key));
  const int n = in.integer("states"), nu = in.integer("inputs"), ny = in.integer("outputs");
  const auto sized = [&](const char* name, int rows, int cols) {
    Eigen::MatrixXd m = in.matrix(name);
    if (m.size() == 0 && rows * cols == 0) return Eigen::MatrixXd(Eigen::MatrixXd::Zero(rows, cols));
    if (m.rows() != rows || m.cols() != cols) {
      throw std::invalid_argument(in.where(name) + ": expected a " + std::to_string(rows) + "x" +
                                  std::to_string(cols) + " matrix (states " + std::to_string(n) +
                                  ", inputs " + std::to_string(nu) + ", outputs " +
                                  std::to_string(ny) + "), got " + std::to_string(m.rows()) +
                                  "x" + std::to_string(m.cols()));
    }
    return m;
  };
  const double ts = in.number("Ts");
  if (!(ts >= 0.0)) throw std::invalid_argument(in.where("Ts") + ": expected a sample period >= 0 s");
  model::LinearModel m;
  try {
    m = model::LinearModel(sized("A", n, n), sized("B", n, nu), sized("C", ny, n),
                           sized("D", ny, nu), ts);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(in.where() + ": " + e.what());
  }
  const auto names = [&](const char* k, int count) {
    std::vector<std::string> v = in.has(k) ? in.texts(k) : std::vector<std::string>{};
    if (!v.empty() && static_cast<int>(v.size()) != count) {
      throw std::invalid_argument(in.where(k) + ": expected " + std::to_string(count) +
                                  " names, got " + std::to_string(v.size()));
    }
    return v;
  };
  m.state_names = names("state_names", n);
  m.input_names = names("input_names", nu);
  m.output_names = names("output_names", ny);
  return m;
}

int edit_distance(std::string_view a, std::string_view b) {
  // Optimal string alignment distance: insertions, deletions, substitutions and adjacent
  // transpositions (the usual typos in a key) each cost one.
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<int>> d(n + 1, std::vector<int>(m + 1));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = static_cast<int>(i);
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = static_cast<int>(j);
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1,
                          d[i - 1][j - 1] + (a[i - 1] != b[j - 1] ? 1 : 0)});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[n][m];
}

std::string closest_key(std::string_view key, const std::vector<std::string>& candidates) {
  std::string best;
  int best_d = 1 << 30;
  for (const auto& c : candidates) {
    const int d = edit_distance(key, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  const int limit = std::max<int>(2, static_cast<int>(key.size()) / 3);
  return best_d <= limit ? best : std::string();
}

}  // namespace flexid::datasets
