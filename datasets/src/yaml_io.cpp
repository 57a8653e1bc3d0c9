#include "flexid/datasets/yaml_io.hpp"

#include <yaml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <random>
#include <set>
#include <stdexcept>
#include <type_traits>
#include <variant>

#include "file_util.hpp"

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

// ---------------------------------------------------------------------------------------------

// The reader parses with libyaml (Debian's libyaml, fuzzed upstream by OSS-Fuzz) into a small
// tree of its own, iteratively (no recursion: a 35 000-deep document cannot overflow the
// stack) and within documented limits checked before anything is allocated for them
// (docs/bad-inputs.md). cv::FileStorage is no longer given text to parse: a 35-byte document
// put its YAML parser into an endless loop, a deep one crashed it, one byte made it allocate
// 103 GB.
namespace {

constexpr std::size_t kMaxDocumentBytes = std::size_t{64} << 20;  // 64 MiB
constexpr int kMaxDepth = 64;
constexpr std::size_t kMaxNodes = std::size_t{4} << 20;  // scalars + containers
constexpr std::size_t kMaxScalarBytes = std::size_t{1} << 20;

struct Node {
  enum class Kind : std::uint8_t { kNone, kInt, kReal, kText, kSeq, kMap };
  Kind kind = Kind::kNone;
  double number = 0.0;
  std::string text;               // kText (and the scalar's text for messages)
  std::vector<std::string> keys;  // kMap, in document order
  std::vector<Node> items;        // kSeq items, kMap values (parallel to keys)
  std::string tag;
  int line = 0;  // 1-based
  const Node* find(std::string_view key) const {
    for (std::size_t i = 0; i < keys.size(); ++i) {
      if (keys[i] == key) return &items[i];
    }
    return nullptr;
  }
  bool is_number() const { return kind == Kind::kInt || kind == Kind::kReal; }
};

// YAML 1.1 plain scalars that are numbers, as OpenCV's reader took them: integers, decimals
// with optional exponent, .inf/.nan in YAML's spellings. Quoted scalars are always text.
bool parse_number(const std::string& s, double& v, bool& integral) {
  if (s.empty()) return false;
  std::string_view t = s;
  bool negative = false;
  if (t[0] == '+' || t[0] == '-') {
    negative = t[0] == '-';
    t.remove_prefix(1);
  }
  if (t == ".inf" || t == ".Inf" || t == ".INF") {
    v = negative ? -HUGE_VAL : HUGE_VAL;
    integral = false;
    return true;
  }
  if ((t == ".nan" || t == ".NaN" || t == ".NAN") && s[0] != '+' && s[0] != '-') {
    v = std::nan("");
    integral = false;
    return true;
  }
  if (t.empty()) return false;
  bool digits = false, dot = false, exp = false;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const char c = t[i];
    if (c >= '0' && c <= '9') {
      digits = true;
    } else if (c == '.' && !dot && !exp) {
      dot = true;
    } else if ((c == 'e' || c == 'E') && digits && !exp) {
      exp = true;
      if (i + 1 < t.size() && (t[i + 1] == '+' || t[i + 1] == '-')) ++i;
      if (i + 1 >= t.size()) return false;
    } else {
      return false;
    }
  }
  if (!digits) return false;
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size()) return false;
  integral = !dot && !exp && std::abs(v) < 2147483648.0;
  return true;
}

// RAII for libyaml's parser and events (a C API, wrapped once).
struct Parser {
  yaml_parser_t p{};
  Parser() {
    if (!yaml_parser_initialize(&p)) throw std::runtime_error("libyaml: out of memory");
  }
  ~Parser() { yaml_parser_delete(&p); }
  Parser(const Parser&) = delete;
  Parser& operator=(const Parser&) = delete;
};
struct Event {
  yaml_event_t e{};
  bool live = false;
  ~Event() {
    if (live) yaml_event_delete(&e);
  }
};

std::shared_ptr<const Node> parse_document(std::string text, const std::string& name) {
  if (text.size() > kMaxDocumentBytes) {
    throw std::invalid_argument(name + ": " + std::to_string(text.size()) +
                                " bytes; a YAML document may have at most 64 MiB");
  }
  // OpenCV writes a "%YAML:1.0" directive that is not YAML: read it as the YAML 1.1 it means.
  if (text.rfind("%YAML:", 0) == 0) {
    const std::size_t eol = text.find('\n');
    text.replace(0, eol == std::string::npos ? text.size() : eol, "%YAML 1.1");
  }
  Parser parser;
  yaml_parser_set_input_string(&parser.p, reinterpret_cast<const unsigned char*>(text.data()),
                               text.size());
  // Containers being built; a finished node is moved into its parent (no pointers into
  // vectors that grow).
  struct Frame {
    Node node;
    bool expecting_key = true;
    std::string key;
  };
  std::vector<Frame> stack;
  std::optional<Node> root;
  std::size_t nodes = 0;
  int documents = 0;
  const auto at = [&](const yaml_mark_t& m) {
    return name + ":" + std::to_string(m.line + 1) + ":" + std::to_string(m.column + 1) + ": ";
  };
  const auto attach = [&](Node&& n, const yaml_mark_t& mark) {
    if (stack.empty()) {
      root = std::move(n);
      return;
    }
    Frame& top = stack.back();
    if (top.node.kind == Node::Kind::kSeq) {
      top.node.items.push_back(std::move(n));
    } else if (top.expecting_key) {
      if (n.kind == Node::Kind::kSeq || n.kind == Node::Kind::kMap) {
        throw std::invalid_argument(at(mark) + "a map key must be plain text");
      }
      if (top.node.find(n.text) != nullptr) {
        throw std::invalid_argument(at(mark) + "duplicate key '" + n.text + "'");
      }
      top.key = n.text;
      top.expecting_key = false;
    } else {
      top.node.keys.push_back(std::move(top.key));
      top.node.items.push_back(std::move(n));
      top.expecting_key = true;
    }
  };
  for (;;) {
    Event ev;
    if (!yaml_parser_parse(&parser.p, &ev.e)) {
      std::string why = parser.p.problem ? parser.p.problem : "syntax error";
      if (parser.p.context) why += std::string(" ") + parser.p.context;
      yaml_mark_t where = parser.p.problem_mark;
      if (parser.p.error == YAML_READER_ERROR) {
        // Encoding errors carry a byte offset, not a mark.
        const std::size_t off = std::min(parser.p.problem_offset, text.size());
        where.line = static_cast<std::size_t>(std::count(text.begin(), text.begin() + off, '\n'));
        const std::size_t bol = text.rfind('\n', off == 0 ? 0 : off - 1);
        where.column = bol == std::string::npos || off == 0 ? off : off - bol - 1;
        char byte[8];
        std::snprintf(byte, sizeof byte, "\\x%02x",
                      off < text.size() ? static_cast<unsigned char>(text[off]) : 0u);
        why += std::string(" (byte ") + byte + ")";
      }
      throw std::invalid_argument(at(where) + "not a valid YAML document: " + why);
    }
    ev.live = true;
    const yaml_mark_t& mark = ev.e.start_mark;
    switch (ev.e.type) {
      case YAML_STREAM_START_EVENT:
      case YAML_NO_EVENT:
        break;
      case YAML_DOCUMENT_START_EVENT:
        if (++documents > 1) {
          throw std::invalid_argument(at(mark) + "a second YAML document; one document per file");
        }
        break;
      case YAML_DOCUMENT_END_EVENT:
        break;
      case YAML_STREAM_END_EVENT:
        if (!root) return std::make_shared<const Node>();
        return std::make_shared<const Node>(std::move(*root));
      case YAML_ALIAS_EVENT:
        throw std::invalid_argument(at(mark) +
                                    "YAML aliases (*name) are not supported in flexid files");
      case YAML_SCALAR_EVENT: {
        if (++nodes > kMaxNodes) {
          throw std::invalid_argument(at(mark) + "more than 4194304 values; not a flexid document");
        }
        if (ev.e.data.scalar.length > kMaxScalarBytes) {
          throw std::invalid_argument(at(mark) + "a value longer than 1 MiB");
        }
        Node n;
        n.line = static_cast<int>(mark.line) + 1;
        n.text.assign(reinterpret_cast<const char*>(ev.e.data.scalar.value),
                      ev.e.data.scalar.length);
        if (ev.e.data.scalar.tag) n.tag = reinterpret_cast<const char*>(ev.e.data.scalar.tag);
        const bool plain = ev.e.data.scalar.style == YAML_PLAIN_SCALAR_STYLE;
        bool integral = false;
        if (plain && (n.text.empty() || n.text == "~" || n.text == "null" || n.text == "Null" ||
                      n.text == "NULL")) {
          n.kind = Node::Kind::kNone;
        } else if (plain && n.tag.empty() && parse_number(n.text, n.number, integral)) {
          n.kind = integral ? Node::Kind::kInt : Node::Kind::kReal;
        } else {
          n.kind = Node::Kind::kText;
        }
        attach(std::move(n), mark);
        break;
      }
      case YAML_SEQUENCE_START_EVENT:
      case YAML_MAPPING_START_EVENT: {
        if (++nodes > kMaxNodes) {
          throw std::invalid_argument(at(mark) + "more than 4194304 values; not a flexid document");
        }
        if (static_cast<int>(stack.size()) >= kMaxDepth) {
          throw std::invalid_argument(at(mark) +
                                      "nested deeper than 64 levels; not a flexid document");
        }
        if (!stack.empty() && stack.back().node.kind == Node::Kind::kMap &&
            stack.back().expecting_key) {
          throw std::invalid_argument(at(mark) + "a map key must be plain text");
        }
        Frame f;
        f.node.kind = ev.e.type == YAML_SEQUENCE_START_EVENT ? Node::Kind::kSeq : Node::Kind::kMap;
        f.node.line = static_cast<int>(mark.line) + 1;
        const yaml_char_t* tag = ev.e.type == YAML_SEQUENCE_START_EVENT
                                     ? ev.e.data.sequence_start.tag
                                     : ev.e.data.mapping_start.tag;
        if (tag) f.node.tag = reinterpret_cast<const char*>(tag);
        stack.push_back(std::move(f));
        break;
      }
      case YAML_SEQUENCE_END_EVENT:
      case YAML_MAPPING_END_EVENT: {
        Node n = std::move(stack.back().node);
        stack.pop_back();
        attach(std::move(n), mark);
        break;
      }
    }
  }
}

std::string describe_type(const Node* n) {
  if (n == nullptr || n->kind == Node::Kind::kNone) return "nothing";
  std::string what;
  switch (n->kind) {
    case Node::Kind::kInt:
      what = "an integer";
      break;
    case Node::Kind::kReal:
      what = "a number";
      break;
    case Node::Kind::kText:
      what = "text '" + n->text.substr(0, 80) + "'";
      break;
    case Node::Kind::kSeq:
      what = "a sequence";
      break;
    case Node::Kind::kMap:
      what = "a map";
      break;
    case Node::Kind::kNone:
      break;
  }
  return what + " (line " + std::to_string(n->line) + ")";
}

}  // namespace

struct YamlReader::Impl {
  std::shared_ptr<const Node> root;  // keeps the tree alive for every child reader
  const Node* node = nullptr;
  std::string file;
  std::string prefix;  // "model." for a child, "" at top level

  std::string where(std::string_view key) const {
    std::string p = prefix + std::string(key);
    if (!p.empty() && p.back() == '.') p.pop_back();
    return p.empty() ? file : file + ": " + p;
  }
  std::vector<std::string> keys() const { return node->keys; }
  const Node* find(std::string_view key) const {
    const Node* n = node->find(key);
    return n != nullptr && n->kind != Node::Kind::kNone ? n : nullptr;
  }
  const Node& get(std::string_view key) const {
    const Node* n = find(key);
    if (n == nullptr) {
      std::string msg = where(key) + ": missing key '" + std::string(key) + "'";
      const std::string near = closest_key(key, keys());
      if (!near.empty()) msg += " (closest key present: '" + near + "')";
      throw std::invalid_argument(msg);
    }
    return *n;
  }
  [[noreturn]] void wrong(std::string_view key, const std::string& expected, const Node& n) const {
    throw std::invalid_argument(where(key) + ": expected " + expected + ", got " +
                                describe_type(&n));
  }
};

YamlReader::YamlReader(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}
YamlReader::~YamlReader() = default;
YamlReader::YamlReader(const YamlReader&) = default;
YamlReader& YamlReader::operator=(const YamlReader&) = default;

YamlReader YamlReader::parse(const std::string& text, const std::string& name) {
  auto impl = std::make_shared<Impl>();
  impl->file = name;
  impl->root = parse_document(text, name);
  impl->node = impl->root.get();
  if (impl->node->kind != Node::Kind::kMap) {
    throw std::invalid_argument(name + ": expected a YAML map of keys at top level, got " +
                                describe_type(impl->node));
  }
  return YamlReader(std::move(impl));
}

YamlReader YamlReader::open(const std::string& path) {
  return parse(detail::read_whole_file(path, kMaxDocumentBytes), path);
}

bool YamlReader::has(std::string_view key) const { return impl_->find(key) != nullptr; }
std::vector<std::string> YamlReader::keys() const { return impl_->keys(); }
bool YamlReader::is_number(std::string_view key) const {
  const Node* n = impl_->find(key);
  return n != nullptr && n->is_number();
}
bool YamlReader::is_text(std::string_view key) const {
  const Node* n = impl_->find(key);
  return n != nullptr && n->kind == Node::Kind::kText;
}
bool YamlReader::is_map(std::string_view key) const {
  const Node* n = impl_->find(key);
  return n != nullptr && n->kind == Node::Kind::kMap;
}
bool YamlReader::is_sequence(std::string_view key) const {
  const Node* n = impl_->find(key);
  return n != nullptr && n->kind == Node::Kind::kSeq;
}
const std::string& YamlReader::file() const { return impl_->file; }
std::string YamlReader::where(std::string_view key) const { return impl_->where(key); }

double YamlReader::number(std::string_view key) const {
  const Node& n = impl_->get(key);
  if (!n.is_number()) impl_->wrong(key, "a number", n);
  return n.number;
}
int YamlReader::integer(std::string_view key) const {
  const Node& n = impl_->get(key);
  if (n.is_number() && n.number == std::floor(n.number) && std::abs(n.number) < 2e9) {
    return static_cast<int>(n.number);
  }
  impl_->wrong(key, "an integer", n);
}
std::string YamlReader::text(std::string_view key) const {
  const Node& n = impl_->get(key);
  if (n.kind != Node::Kind::kText) impl_->wrong(key, "text", n);
  return n.text;
}
std::vector<double> YamlReader::numbers(std::string_view key) const {
  const Node& n = impl_->get(key);
  if (n.is_number()) return {n.number};  // a one-element sequence written flat
  if (n.kind != Node::Kind::kSeq) impl_->wrong(key, "a sequence of numbers", n);
  std::vector<double> out;
  out.reserve(n.items.size());
  for (const Node& it : n.items) {
    if (!it.is_number()) {
      impl_->wrong(std::string(key) + "[" + std::to_string(out.size()) + "]", "a number", it);
    }
    out.push_back(it.number);
  }
  return out;
}
std::vector<std::string> YamlReader::texts(std::string_view key) const {
  const Node& n = impl_->get(key);
  if (n.kind == Node::Kind::kText) return {n.text};
  if (n.kind != Node::Kind::kSeq) impl_->wrong(key, "a sequence of text", n);
  std::vector<std::string> out;
  for (const Node& it : n.items) {
    if (it.kind != Node::Kind::kText) {
      impl_->wrong(std::string(key) + "[" + std::to_string(out.size()) + "]", "text", it);
    }
    out.push_back(it.text);
  }
  return out;
}
Eigen::MatrixXd YamlReader::matrix(std::string_view key) const {
  const Node& n = impl_->get(key);
  if (n.kind == Node::Kind::kMap) {
    // OpenCV's !!opencv-matrix: rows, cols, dt, data (row-major). The sizes are checked
    // against the data present before anything is allocated.
    const Node* rows = n.find("rows");
    const Node* cols = n.find("cols");
    const Node* data = n.find("data");
    if (rows == nullptr || cols == nullptr || data == nullptr) {
      impl_->wrong(key, "a matrix (an opencv-matrix map with rows, cols, data)", n);
    }
    const auto dim = [&](const Node* d, const char* what) {
      if (d->kind != Node::Kind::kInt || d->number < 0) {
        impl_->wrong(std::string(key) + "." + what, "a non-negative integer", *d);
      }
      return static_cast<std::size_t>(d->number);
    };
    const std::size_t r = dim(rows, "rows"), c = dim(cols, "cols");
    const std::size_t count = data->kind == Node::Kind::kSeq ? data->items.size()
                              : data->is_number()            ? 1
                                                             : 0;
    if ((data->kind != Node::Kind::kSeq && !data->is_number()) || (c != 0 && r > count / c) ||
        r * c != count) {
      throw std::invalid_argument(impl_->where(key) + ": malformed matrix: rows " +
                                  std::to_string(r) + " x cols " + std::to_string(c) + " needs " +
                                  "that many data values, got " + std::to_string(count) +
                                  " (line " + std::to_string(n.line) + ")");
    }
    Eigen::MatrixXd out(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c));
    for (std::size_t k = 0; k < count; ++k) {
      const Node& v = data->kind == Node::Kind::kSeq ? data->items[k] : *data;
      if (!v.is_number())
        impl_->wrong(std::string(key) + ".data[" + std::to_string(k) + "]", "a number", v);
      out(static_cast<Eigen::Index>(k / c), static_cast<Eigen::Index>(k % c)) = v.number;
    }
    return out;
  }
  if (n.is_number()) return Eigen::MatrixXd::Constant(1, 1, n.number);
  if (n.kind != Node::Kind::kSeq) impl_->wrong(key, "a matrix", n);
  if (n.items.empty()) return Eigen::MatrixXd(0, 0);
  if (n.items[0].kind != Node::Kind::kSeq) {
    const std::vector<double> v = numbers(key);
    return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
  }
  const std::size_t cols = n.items[0].items.size();
  for (std::size_t i = 0; i < n.items.size(); ++i) {
    const Node& row = n.items[i];
    const std::string row_key = std::string(key) + "[" + std::to_string(i) + "]";
    if (row.kind != Node::Kind::kSeq)
      impl_->wrong(row_key, "a sequence of numbers (a matrix row)", row);
    if (row.items.size() != cols) {
      throw std::invalid_argument(impl_->where(row_key) + ": expected " + std::to_string(cols) +
                                  " columns like row 0, got " + std::to_string(row.items.size()) +
                                  " (line " + std::to_string(row.line) + ")");
    }
    for (const Node& v : row.items) {
      if (!v.is_number()) impl_->wrong(row_key, "numbers only", v);
    }
  }
  Eigen::MatrixXd out(static_cast<Eigen::Index>(n.items.size()), static_cast<Eigen::Index>(cols));
  for (std::size_t i = 0; i < n.items.size(); ++i)
    for (std::size_t j = 0; j < cols; ++j) out(i, j) = n.items[i].items[j].number;
  return out;
}
YamlReader YamlReader::child(std::string_view key) const {
  const Node& n = impl_->get(key);
  if (n.kind != Node::Kind::kMap) impl_->wrong(key, "a map", n);
  auto impl = std::make_shared<Impl>(*impl_);
  impl->node = &n;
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
    if (m.size() == 0 && rows * cols == 0)
      return Eigen::MatrixXd(Eigen::MatrixXd::Zero(rows, cols));
    if (m.rows() != rows || m.cols() != cols) {
      throw std::invalid_argument(in.where(name) + ": expected a " + std::to_string(rows) + "x" +
                                  std::to_string(cols) + " matrix (states " + std::to_string(n) +
                                  ", inputs " + std::to_string(nu) + ", outputs " +
                                  std::to_string(ny) + "), got " + std::to_string(m.rows()) + "x" +
                                  std::to_string(m.cols()));
    }
    return m;
  };
  const double ts = in.number("Ts");
  if (!(ts >= 0.0))
    throw std::invalid_argument(in.where("Ts") + ": expected a sample period >= 0 s");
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

}  // namespace flexid::datasets
