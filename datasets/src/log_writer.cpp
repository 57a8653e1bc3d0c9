// LogWriter and write_log: buffered rows to a log and its sidecar.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "file_util.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/version.hpp"
#include "line_reader.hpp"
#include "log_io_internal.hpp"

namespace flexid::datasets {
namespace {

std::string sys_error(const std::string& what, const std::string& path) {
  return what + " '" + path + "': " + std::strerror(errno);
}

using detail::check_columns_for_writing;
using detail::join;

}  // namespace

struct LogWriter::Impl {
  std::string path;
  LogMetadata meta;
  LogWriterOptions options;
  int fd = -1;
  std::string buffer;
  std::int64_t rows = 0;
  double last_time = -std::numeric_limits<double>::infinity();
  std::chrono::steady_clock::time_point last_flush;

  void write_out() {
    std::size_t done = 0;
    while (done < buffer.size()) {
      const ssize_t n = ::write(fd, buffer.data() + done, buffer.size() - done);
      if (n < 0) {
        if (errno == EINTR) continue;
        throw std::runtime_error(sys_error("cannot write log", path));
      }
      done += static_cast<std::size_t>(n);
    }
    buffer.clear();
    last_flush = std::chrono::steady_clock::now();
  }
};

LogWriter::LogWriter(const std::string& path, LogMetadata metadata, const LogWriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  check_columns_for_writing(metadata.columns);
  if (!(metadata.sample_period_s > 0.0) || !std::isfinite(metadata.sample_period_s)) {
    throw std::invalid_argument("LogWriter: sample period must be > 0 s, got " +
                                detail::format_double(metadata.sample_period_s));
  }
  if (metadata.start_time_utc.empty()) metadata.start_time_utc = detail::utc_timestamp_now();
  if (metadata.flexid_version.empty()) metadata.flexid_version = FLEXID_VERSION;
  const std::string side = sidecar_path(path);
  if (!options.overwrite) {
    for (const auto& f : {path, side}) {
      if (std::filesystem::exists(f)) {
        throw std::runtime_error("refusing to overwrite existing file '" + f +
                                 "' (--force replaces it)");
      }
    }
  }
  check_not_an_input(path);
  check_not_an_input(side);
  const int flags = O_WRONLY | O_CREAT | O_CLOEXEC | (options.overwrite ? O_TRUNC : O_EXCL);
  impl_->fd = ::open(path.c_str(), flags, 0644);
  if (impl_->fd < 0) {
    if (errno == EEXIST) {
      throw std::runtime_error("refusing to overwrite existing file '" + path +
                               "' (--force replaces it)");
    }
    throw std::runtime_error(sys_error("cannot create log", path));
  }
  impl_->path = path;
  impl_->options = options;
  impl_->meta = std::move(metadata);
  try {
    write_log_metadata(side, impl_->meta, options.overwrite);
  } catch (...) {
    ::close(impl_->fd);
    ::unlink(path.c_str());  // Empty and created by us a moment ago.
    throw;
  }
  impl_->buffer.reserve(options.max_buffer_bytes + 4096);
  impl_->buffer = join(impl_->meta.columns, ",") + "\n";
  impl_->write_out();
}

LogWriter::~LogWriter() {
  if (!impl_) return;
  try {
    close();
  } catch (...) {
    // A destructor cannot report; close() explicitly to see write errors.
  }
}
LogWriter::LogWriter(LogWriter&&) noexcept = default;
LogWriter& LogWriter::operator=(LogWriter&&) noexcept = default;

void LogWriter::append(std::span<const double> row) {
  Impl& s = *impl_;
  if (s.fd < 0) throw std::logic_error("LogWriter: append after close on '" + s.path + "'");
  if (row.size() != s.meta.columns.size()) {
    throw std::invalid_argument("LogWriter '" + s.path + "': row has " +
                                std::to_string(row.size()) + " values, expected " +
                                std::to_string(s.meta.columns.size()));
  }
  for (std::size_t j = 0; j < row.size(); ++j) {
    if (!std::isfinite(row[j])) {
      throw std::invalid_argument("LogWriter '" + s.path + "': column '" + s.meta.columns[j] +
                                  "' of row " + std::to_string(s.rows) + " is not finite");
    }
  }
  if (!(row[0] > s.last_time)) {
    throw std::invalid_argument("LogWriter '" + s.path + "': time " +
                                detail::format_double(row[0]) + " s of row " +
                                std::to_string(s.rows) + " is not after the previous " +
                                detail::format_double(s.last_time) + " s");
  }
  s.last_time = row[0];
  char cell[40];
  for (std::size_t j = 0; j < row.size(); ++j) {
    const auto r = std::to_chars(cell, cell + sizeof cell - 1, row[j]);
    *r.ptr = j + 1 < row.size() ? ',' : '\n';
    s.buffer.append(cell, r.ptr + 1);
  }
  ++s.rows;
  if (s.buffer.size() >= s.options.max_buffer_bytes ||
      std::chrono::steady_clock::now() - s.last_flush >=
          std::chrono::duration<double>(s.options.flush_interval_s)) {
    s.write_out();
  }
}

void LogWriter::append(const Eigen::Ref<const Eigen::VectorXd>& row) {
  append(std::span<const double>(row.data(), static_cast<std::size_t>(row.size())));
}

void LogWriter::flush() {
  if (impl_->fd >= 0) impl_->write_out();
}

void LogWriter::close() {
  Impl& s = *impl_;
  if (s.fd < 0) return;
  s.write_out();
  const int fd = s.fd;
  s.fd = -1;
  if (s.options.fsync_on_close && ::fsync(fd) != 0) {
    ::close(fd);
    throw std::runtime_error(sys_error("cannot sync log", s.path));
  }
  if (::close(fd) != 0) throw std::runtime_error(sys_error("cannot close log", s.path));
}

std::int64_t LogWriter::rows_written() const { return impl_->rows; }
const std::string& LogWriter::path() const { return impl_->path; }
const LogMetadata& LogWriter::metadata() const { return impl_->meta; }

void write_log(const std::string& path, const Dataset& data, LogMetadata metadata,
               const LogWriterOptions& options) {
  metadata.sample_period_s = data.sample_period_s();
  metadata.columns.clear();
  metadata.columns.emplace_back(columns::kTime);
  std::vector<int> source;  // data column per log column; -1: generated time
  source.push_back(data.has(columns::kTime) ? data.index(columns::kTime) : -1);
  for (int j = 0; j < data.column_count(); ++j) {
    if (data.names()[j] == columns::kTime) continue;
    metadata.columns.push_back(data.names()[j]);
    source.push_back(j);
  }
  LogWriter w(path, std::move(metadata), options);
  std::vector<double> row(source.size());
  for (int i = 0; i < data.samples(); ++i) {
    for (std::size_t j = 0; j < source.size(); ++j) {
      row[j] = source[j] < 0 ? i * data.sample_period_s() : data.data()(i, source[j]);
    }
    w.append(row);
  }
  w.close();
}

}  // namespace flexid::datasets
