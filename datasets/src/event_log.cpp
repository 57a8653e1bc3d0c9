#include "flexid/datasets/event_log.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "flexid/datasets/output_file.hpp"

namespace flexid::datasets {

std::string events_path(const std::string& log_path) { return log_path + ".events.csv"; }

EventLogWriter::EventLogWriter(const std::string& path, bool overwrite) : path_(path) {
  check_not_an_input(path);
  const int flags = O_WRONLY | O_CREAT | O_CLOEXEC | O_NOFOLLOW | (overwrite ? O_TRUNC : O_EXCL);
  fd_ = ::open(path.c_str(), flags, 0644);
  if (fd_ < 0) {
    if (errno == EEXIST) {
      throw std::runtime_error("refusing to overwrite existing file '" + path +
                               "' (--force replaces it)");
    }
    throw std::runtime_error("cannot create events file '" + path + "': " + std::strerror(errno));
  }
  buffer_ = "host_time_unix_s,kind,bytes,peer,sequence,value\n";
  flush();
}

EventLogWriter::~EventLogWriter() {
  try {
    close();
  } catch (...) {
    // A destructor cannot report; close() explicitly to see write errors.
  }
}

void EventLogWriter::append(const EventRow& e) {
  char line[192];
  const int n = std::snprintf(line, sizeof line, "%.6f,%.*s,%u,%.*s,%llu,%.17g\n",
                              e.host_time_unix_s, static_cast<int>(e.kind.size()), e.kind.data(),
                              e.bytes, static_cast<int>(e.peer.size()), e.peer.data(),
                              static_cast<unsigned long long>(e.sequence), e.value);
  if (n > 0) buffer_.append(line, static_cast<std::size_t>(std::min<int>(n, sizeof line - 1)));
  ++rows_;
  if (buffer_.size() > 64 * 1024) flush();
}

void EventLogWriter::flush() {
  if (fd_ < 0) return;
  std::size_t done = 0;
  while (done < buffer_.size()) {
    const ssize_t n = ::write(fd_, buffer_.data() + done, buffer_.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("cannot write events file '" + path_ + "': " + std::strerror(errno));
    }
    done += static_cast<std::size_t>(n);
  }
  buffer_.clear();
}

void EventLogWriter::close() {
  if (fd_ < 0) return;
  flush();
  ::fsync(fd_);
  ::close(fd_);
  fd_ = -1;
}

}  // namespace flexid::datasets
