// YamlWriter: the recorded document, its emission through cv::FileStorage and the long-text splice.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <set>
#include <stdexcept>
#include <type_traits>
#include <variant>

#include "file_util.hpp"
#include "flexid/datasets/yaml_io.hpp"

namespace flexid::datasets {
namespace {

bool valid_key(std::string_view key) {
  if (key.empty()) return false;
  const auto alpha = [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
  };
  if (!alpha(key[0])) return false;
  return std::all_of(key.begin(), key.end(),
                     [&](char c) { return alpha(c) || (c >= '0' && c <= '9'); });
}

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
    std::vector<std::string> long_texts;  // spliced in after OpenCV has written the rest
    cv::FileStorage fs(json ? "document.json" : "document.yml",
                       cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    for (const auto& [k, v] : ops) {
      if (std::holds_alternative<EndMap>(v)) {
        fs << "}";
        continue;
      }
      // Text goes through FileStorage::write, never operator<<: operator<< reads a leading
      // '{', '[', '}' or ']' as structure, so "]0.1.0" threw and "{x" opened a map
      // (fuzz_documents).
      if (const auto* text = std::get_if<std::string>(&v)) {
        fs.write(k, for_opencv(*text, long_texts));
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
            } else if constexpr (std::is_same_v<T, std::vector<double>>) {
              fs << "[";
              for (const auto& e : x) fs << e;
              fs << "]";
            } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
              fs << "[";
              for (const auto& e : x) fs.write(cv::String(), for_opencv(e, long_texts));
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
    for (std::size_t i = 0; i < long_texts.size(); ++i) {
      const std::string token = placeholder(i);
      const std::size_t at = clean.find(token);
      if (at == std::string::npos) throw std::logic_error("YamlWriter: lost a long text");
      const bool quoted =
          at > 0 && clean[at - 1] == '"' && clean.compare(at + token.size(), 1, "\"") == 0;
      clean.replace(quoted ? at - 1 : at, token.size() + (quoted ? 2 : 0),
                    double_quoted(long_texts[i]));
    }
    return clean;
  }

  // OpenCV refuses to write a string longer than its line buffer ("The written string is too
  // long", about 4 KiB, found by fuzz_documents: a sidecar with a long description loaded but
  // could not be saved again). Longer text is written as a placeholder and spliced in afterwards
  // as a double-quoted scalar, which YAML 1.1 and JSON read alike.
  static constexpr std::size_t kOpenCvTextLimit = 1000;
  std::string placeholder(std::size_t i) const {
    // Closed by "_end" so that placeholder 1 is not a prefix of placeholder 10.
    return "flexid_long_text_" + std::to_string(nonce_) + "_" + std::to_string(i) + "_end";
  }
  std::string for_opencv(const std::string& text, std::vector<std::string>& long_texts) const {
    if (text.size() <= kOpenCvTextLimit) return text;
    long_texts.push_back(text);
    return placeholder(long_texts.size() - 1);
  }
  static std::string double_quoted(const std::string& text) {
    std::string out = "\"";
    out.reserve(text.size() + 2);
    for (const unsigned char c : text) {
      if (c == '"' || c == '\\') {
        out += '\\';
        out += static_cast<char>(c);
      } else if (c < 0x20 || c == 0x7f) {
        char b[8];
        std::snprintf(b, sizeof b, "\\u%04x", static_cast<unsigned>(c));
        out += b;
      } else {
        out += static_cast<char>(c);
      }
    }
    out += '"';
    return out;
  }
  // Makes the placeholders of one writer unlike any text it could be given.
  std::uint64_t nonce_ = std::random_device{}() * 0x9E3779B97F4A7C15ull ^ std::random_device{}();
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
void YamlWriter::write(std::string_view key, const std::string& value) { impl_->add(key, value); }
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

}  // namespace flexid::datasets
