#pragma once
// Internal: the buffered line reader shared by the log reader (log_reader.cpp) and the importer of
// other tools' files (log_import*.cpp). Memory is one buffer of at most about 1 MiB: a line longer
// than kMaxLineBytes is an error, so a file without line ends cannot make a reader grow without
// limit.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "flexid/datasets/output_file.hpp"

namespace flexid::datasets::detail {

/// Longest line the readers accept, without its line end (docs/log-format.md).
inline constexpr std::size_t kMaxLineBytes = std::size_t{1} << 20;

class LineReader {
 public:
  /// Throws std::runtime_error naming the file when it cannot be opened.
  explicit LineReader(const std::string& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) {
      throw std::runtime_error("cannot open log '" + path + "': " + std::strerror(errno));
    }
    note_input_file(path);
    // A small file needs no megabyte of buffer (nor a fuzzer's many small inputs); a larger one
    // is read in chunks of the largest size, as its lines might need it anyway.
    struct stat st {};
    const std::size_t size = ::fstat(fd_, &st) == 0 && st.st_size >= 0
                                 ? static_cast<std::size_t>(st.st_size) + 2
                                 : kMaxBufferBytes;
    buf_.resize(std::clamp(size, kMinBufferBytes, kMaxBufferBytes));
  }
  ~LineReader() {
    if (fd_ >= 0) ::close(fd_);
  }
  LineReader(const LineReader&) = delete;
  LineReader& operator=(const LineReader&) = delete;

  /// Next line without its "\n" (and "\r"); terminated is false for a last line without "\n".
  /// Throws std::invalid_argument "file:line: line longer than ..." past kMaxLineBytes.
  bool next(std::string_view& line, bool& terminated) {
    for (;;) {
      const char* start = buf_.data() + begin_;
      const void* nl = std::memchr(start, '\n', end_ - begin_);
      if (nl) {
        const std::size_t len = static_cast<const char*>(nl) - start;
        line = std::string_view(start, len);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        begin_ += len + 1;
        terminated = true;
        ++line_number_;
        check_length(line.size());
        return true;
      }
      if (eof_) {
        if (begin_ == end_) return false;
        line = std::string_view(buf_.data() + begin_, end_ - begin_);
        begin_ = end_;
        terminated = false;
        ++line_number_;
        check_length(line.size());
        return true;
      }
      fill();
    }
  }
  std::int64_t line_number() const { return line_number_; }
  bool at_end() {
    while (begin_ == end_ && !eof_) fill();
    return begin_ == end_ && eof_;
  }

 private:
  void check_length(std::size_t n) const {
    if (n > kMaxLineBytes) too_long(line_number_);
  }
  [[noreturn]] void too_long(std::int64_t line) const {
    throw std::invalid_argument(path_ + ":" + std::to_string(line) + ": line longer than " +
                                std::to_string(kMaxLineBytes) +
                                " bytes (expected one sample per line; is this a text file?)");
  }
  void fill() {
    if (begin_ > 0) {
      std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
      end_ -= begin_;
      begin_ = 0;
    }
    if (end_ == buf_.size()) {
      // The buffer holds one partial line (a pipe, or a file that grew since it was opened):
      // grow, up to the longest line.
      if (buf_.size() >= kMaxBufferBytes) too_long(line_number_ + 1);
      buf_.resize(std::min(2 * buf_.size(), kMaxBufferBytes));
    }
    for (;;) {
      const ssize_t n = ::read(fd_, buf_.data() + end_, buf_.size() - end_);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        throw std::runtime_error("cannot read log '" + path_ + "': " + std::strerror(errno));
      }
      if (n == 0) eof_ = true;
      end_ += static_cast<std::size_t>(n);
      return;
    }
  }

  static constexpr std::size_t kMinBufferBytes = std::size_t{4} << 10;
  // Room for a longest line and its "\r\n".
  static constexpr std::size_t kMaxBufferBytes = kMaxLineBytes + 2;

  std::string path_;
  int fd_ = -1;
  std::vector<char> buf_;
  std::size_t begin_ = 0, end_ = 0;
  bool eof_ = false;
  std::int64_t line_number_ = 0;
};

/// Leading spaces/tabs and trailing spaces/tabs/CR removed (CRLF files, padded cells).
inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

/// "a, b, c" for messages.
inline std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

enum class CellStatus { kOk, kEmpty, kNotNumber, kNotFinite };

/// One numeric cell, already trimmed (and unquoted): the one number syntax of every log reader
/// (from_chars: shortest round trip; a leading '+' allowed; inf, nan and out-of-range values
/// are kNotFinite).
inline CellStatus parse_number_cell(std::string_view cell, double& out) {
  if (cell.empty()) return CellStatus::kEmpty;
  if (cell.front() == '+') cell.remove_prefix(1);
  const auto r = std::from_chars(cell.data(), cell.data() + cell.size(), out);
  if (r.ec == std::errc::result_out_of_range) return CellStatus::kNotFinite;
  if (r.ec != std::errc() || r.ptr != cell.data() + cell.size()) return CellStatus::kNotNumber;
  if (!std::isfinite(out)) return CellStatus::kNotFinite;
  return CellStatus::kOk;
}

}  // namespace flexid::datasets::detail
