#include "file_util.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>

namespace flexid::datasets {
namespace fs = std::filesystem;

namespace {
std::string sys_error(const std::string& what, const std::string& path) {
  return what + " '" + path + "': " + std::strerror(errno);
}
}  // namespace

namespace {
struct InputGuard {
  std::atomic<bool> on{false};
  std::mutex mutex;
  std::map<std::pair<dev_t, ino_t>, std::string> inputs;
};
InputGuard& input_guard() {
  static InputGuard g;
  return g;
}
}  // namespace

void enable_input_guard(bool on) { input_guard().on.store(on); }

void note_input_file(const std::string& path) {
  InputGuard& g = input_guard();
  if (!g.on.load()) return;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return;
  std::lock_guard<std::mutex> lock(g.mutex);
  g.inputs.emplace(std::make_pair(st.st_dev, st.st_ino), path);
}

void release_input_file(const std::string& path) {
  InputGuard& g = input_guard();
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return;
  std::lock_guard<std::mutex> lock(g.mutex);
  g.inputs.erase({st.st_dev, st.st_ino});
}

void check_not_an_input(const std::string& path) {
  InputGuard& g = input_guard();
  if (!g.on.load()) return;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return;  // Does not exist (yet): nothing to clobber.
  std::lock_guard<std::mutex> lock(g.mutex);
  const auto it = g.inputs.find({st.st_dev, st.st_ino});
  if (it == g.inputs.end()) return;
  throw std::runtime_error("refusing to write '" + path + "': it is " +
                           (it->second == path ? "a file" : "'" + it->second + "', a file") +
                           " this command read as input (choose another output; --force does "
                           "not replace an input)");
}

namespace {
void write_all(int fd, std::string_view bytes, const std::string& path) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(sys_error("cannot write", path));
    }
    done += static_cast<std::size_t>(n);
  }
}
}  // namespace

AtomicFileWriter::AtomicFileWriter(const std::string& path, bool overwrite, unsigned mode)
    : path_(path), overwrite_(overwrite) {
  check_not_an_input(path);
  if (!overwrite && fs::exists(path)) {
    throw std::runtime_error("refusing to overwrite existing file '" + path +
                             "' (--force replaces it)");
  }
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::random_device rd;
  std::string name = target.filename().string();
  name.insert(0, 1, '.');
  name += ".tmp";
  name += std::to_string(rd());
  tmp_ = (dir / name).string();
  fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW,
               static_cast<mode_t>(mode & 0600));
  if (fd_ < 0) throw std::runtime_error(sys_error("cannot create", tmp_));
  ::fchmod(fd_, static_cast<mode_t>(mode));  // data files: 0644 whatever the umask; keys 0600
}

AtomicFileWriter::~AtomicFileWriter() {
  if (fd_ >= 0) ::close(fd_);
  if (!tmp_.empty()) ::unlink(tmp_.c_str());
}

void AtomicFileWriter::write(std::string_view bytes) {
  if (fd_ < 0) throw std::logic_error("AtomicFileWriter: write after commit");
  write_all(fd_, bytes, tmp_);
}

void AtomicFileWriter::commit() {
  if (fd_ < 0) throw std::logic_error("AtomicFileWriter: commit twice");
  const int fd = fd_;
  fd_ = -1;
  if (::fsync(fd) != 0 || ::close(fd) != 0)
    throw std::runtime_error(sys_error("cannot write", tmp_));
  if (overwrite_) {
    check_not_an_input(path_);
    if (::rename(tmp_.c_str(), path_.c_str()) != 0) {
      throw std::runtime_error(sys_error("cannot replace", path_));
    }
    tmp_.clear();
    return;
  }
  // link() fails with EEXIST when path appeared meanwhile: no race can clobber a user's file.
  if (::link(tmp_.c_str(), path_.c_str()) != 0) {
    if (errno == EEXIST) {
      throw std::runtime_error("refusing to overwrite existing file '" + path_ +
                               "' (--force replaces it)");
    }
    throw std::runtime_error(sys_error("cannot create", path_));
  }
}

void write_file_atomically(const std::string& path, std::string_view contents, bool overwrite,
                           unsigned mode) {
  AtomicFileWriter w(path, overwrite, mode);
  w.write(contents);
  w.commit();
}

AppendOnlyFile::AppendOnlyFile(const std::string& path, unsigned mode) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC | O_NOFOLLOW,
               static_cast<mode_t>(mode));
  if (fd_ < 0) {
    if (errno == EEXIST) {
      throw std::runtime_error("refusing to overwrite existing file '" + path + "'");
    }
    throw std::runtime_error(sys_error("cannot create", path));
  }
}

AppendOnlyFile::~AppendOnlyFile() {
  if (fd_ >= 0) ::close(fd_);
}

void AppendOnlyFile::append(std::string_view bytes) { write_all(fd_, bytes, path_); }

}  // namespace flexid::datasets

namespace flexid::datasets::detail {
namespace fs = std::filesystem;

namespace {
std::string sys_error(const std::string& what, const std::string& path) {
  return what + " '" + path + "': " + std::strerror(errno);
}
}  // namespace

std::string read_whole_file(const std::string& path, std::size_t max_bytes) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(sys_error("cannot open", path));
  note_input_file(path);
  // In pieces, so that /dev/zero or a FIFO that never ends stops at the limit instead of
  // growing without bound.
  std::string out;
  std::array<char, 65536> buf;
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto n = static_cast<std::size_t>(in.gcount());
    if (n > max_bytes - std::min(max_bytes, out.size())) {
      throw std::runtime_error(path + ": larger than " + std::to_string(max_bytes >> 20) +
                               " MiB, the limit for this kind of file (docs/bad-inputs.md)");
    }
    out.append(buf.data(), n);
  }
  if (in.bad()) throw std::runtime_error(sys_error("cannot read", path));
  return out;
}

std::string format_double(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string utc_timestamp_now() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[40];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  char out[48];
  std::snprintf(out, sizeof out, "%s.%03dZ", buf, static_cast<int>(ms));
  return out;
}

}  // namespace flexid::datasets::detail
