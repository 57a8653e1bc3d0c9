#include "output.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <iostream>
#include <streambuf>

#include "flexid/version.hpp"
#include "flexid_git_revision.hpp"

namespace flexid::cli {
namespace {

// A stream that discards what it is given (results() under --quiet or --format json).
class NullBuffer : public std::streambuf {
 protected:
  int overflow(int c) override { return traits_type::not_eof(c); }
  std::streamsize xsputn(const char*, std::streamsize n) override { return n; }
};
std::ostream& null_stream() {
  static NullBuffer buffer;
  static std::ostream stream(&buffer);
  return stream;
}

struct Recorded {
  nlohmann::json result = nlohmann::json::object();
  std::vector<std::string> written;
  std::vector<std::string> warnings;
};
Recorded& recorded() {
  static Recorded r;
  return r;
}

}  // namespace

OutputSettings& output_settings() {
  static OutputSettings s;
  return s;
}

bool quiet() { return output_settings().verbosity == Verbosity::kQuiet; }
bool verbose() { return output_settings().verbosity == Verbosity::kVerbose; }
bool json_output() { return output_settings().format == OutputFormat::kJson; }

std::ostream& results() { return quiet() || json_output() ? null_stream() : std::cout; }
void print_result(const char* format, ...) {
  std::va_list args;
  va_start(args, format);
  char small[512];
  std::va_list copy;
  va_copy(copy, args);
  const int n = std::vsnprintf(small, sizeof small, format, copy);
  va_end(copy);
  if (n >= 0 && static_cast<std::size_t>(n) < sizeof small) {
    results() << small;
  } else if (n > 0) {
    std::string big(static_cast<std::size_t>(n) + 1, '\0');
    std::vsnprintf(big.data(), big.size(), format, args);
    big.resize(static_cast<std::size_t>(n));
    results() << big;
  }
  va_end(args);
}

std::ostream& progress() { return quiet() ? null_stream() : std::cerr; }
std::ostream& detail() { return verbose() ? std::cerr : null_stream(); }

void warn(const std::string& command, const std::string& text) {
  recorded().warnings.push_back(text);
  std::cerr << "flexid " << command << ": warning: " << text << "\n";
}

void record_warning(const std::string& text) { recorded().warnings.push_back(text); }

nlohmann::json& summary() { return recorded().result; }
void record_written(const std::string& path) { recorded().written.push_back(path); }

nlohmann::json json_envelope(const std::string& command, int exit_code, const std::string& error) {
  nlohmann::json j;
  j["flexid_version"] = std::string(FLEXID_VERSION) + " (" FLEXID_GIT_REVISION ")";
  j["command"] = command;
  j["exit_code"] = exit_code;
  j["wrote"] = recorded().written;
  j["warnings"] = recorded().warnings;
  j["result"] = recorded().result;
  if (!error.empty()) j["error"] = error;
  return j;
}

nlohmann::json to_json(double x) {
  if (!std::isfinite(x)) return nullptr;
  return x;
}

nlohmann::json to_json(const Eigen::Ref<const Eigen::VectorXd>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(to_json(v(i)));
  return a;
}

}  // namespace flexid::cli
