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
