// YamlReader: libyaml parse into a bounded tree, key lookup, typed getters and error locations.
#include <yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <stdexcept>

#include "file_util.hpp"
#include "flexid/datasets/yaml_io.hpp"

namespace flexid::datasets {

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

}  // namespace flexid::datasets
