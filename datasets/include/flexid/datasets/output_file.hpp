#pragma once
// The one way flexid writes a file it produces (logs, models, controllers, reports, scripts).
#include <string>
#include <string_view>

namespace flexid::datasets {

/// Writes `contents` to `path` atomically and without ever writing through a link: the data go
/// to a temporary with a fresh random name in the same folder, created with O_CREAT | O_EXCL (a
/// file or symlink planted under a predictable name cannot be followed), fsync'ed, then renamed
/// over `path` (overwrite: a symlink at `path` is replaced, its target untouched) or hard-linked to
/// it (no overwrite: fails when `path` exists, even as a dangling symlink, so a user's file is
/// never replaced by accident). Readers never see half a file. `mode` (0644 for data; 0600 for
/// secrets such as rig keys) is set whatever the umask; the temporary is never readable by others
/// before it is. Throws std::runtime_error naming the file and the system's reason.
void write_file_atomically(const std::string& path, std::string_view contents, bool overwrite,
                           unsigned mode = 0644);

/// write_file_atomically for contents too large to hold: write() them in pieces, then commit()
/// (fsync, then rename or link as above). Destroyed uncommitted (an exception, a stop), the
/// temporary is removed and `path` is untouched. The overwrite check is made on construction,
/// before anything is computed, and again (race-free) on commit.
class AtomicFileWriter {
 public:
  AtomicFileWriter(const std::string& path, bool overwrite, unsigned mode = 0644);
  ~AtomicFileWriter();
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;
  void write(std::string_view bytes);
  void commit();

 private:
  std::string path_, tmp_;
  bool overwrite_;
  int fd_ = -1;
};

/// A journal: a new file (O_EXCL: never an existing one, never through a link) to which each
/// append() goes in one write(2) at the end, so that a process killed at any moment (SIGKILL)
/// leaves every completed append on disk and at most one torn last line. Throws
/// std::runtime_error naming the file.
class AppendOnlyFile {
 public:
  explicit AppendOnlyFile(const std::string& path, unsigned mode = 0644);
  ~AppendOnlyFile();
  AppendOnlyFile(const AppendOnlyFile&) = delete;
  AppendOnlyFile& operator=(const AppendOnlyFile&) = delete;
  void append(std::string_view bytes);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

/// The input guard. Once enabled (the flexid executable does, first thing), every file a
/// datasets reader opens (YAML documents, logs, imported files, hashed report inputs) is
/// remembered by device and inode, and writing over any of them is refused with or without
/// --force: `design --model m.yaml --out m.yaml --force` would otherwise replace the model it
/// read, `rig run --controller C.yaml --out C.csv` the controller (as the log's sidecar). A
/// symlink or hard link to an input is the input. Off by default for library users and tests.
void enable_input_guard(bool on = true);
/// Remembers path as an input (when the guard is on). Called by the readers.
void note_input_file(const std::string& path);
/// Takes path off the inputs: for a command that updates a file it read on purpose and keeps
/// everything the file held (a resumed campaign rewrites its own campaign.yaml and summary.csv
/// with every earlier row in them).
void release_input_file(const std::string& path);
/// Throws std::runtime_error naming both paths when path (if it exists) is a file this
/// process read while the guard was on.
void check_not_an_input(const std::string& path);

}  // namespace flexid::datasets
