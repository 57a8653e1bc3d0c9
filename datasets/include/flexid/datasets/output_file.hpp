#pragma once
// The one way flexid writes a file it produces (logs, models, controllers, reports, scripts).
#include <string>
#include <string_view>

namespace flexid::datasets {

/// Writes `contents` to `path` atomically and without ever writing through a link: the data go
/// to a temporary with a fresh random name in the same folder, created with O_CREAT | O_EXCL (a
/// file or symlink planted under a predictable name cannot be followed), fsync'ed, then renamed
/// over `path` (overwrite: a symlink at `path` is replaced, its target untouched) or hard-linked to it (no overwrite: fails when `path` exists, even as a
/// dangling symlink, so a user's file is never replaced by accident). Readers never see half a
/// file. `mode` (0644 for data; 0600 for secrets such as rig keys) is set whatever the umask;
/// the temporary is never readable by others before it is. Throws std::runtime_error naming
/// the file and the system's reason.
void write_file_atomically(const std::string& path, std::string_view contents, bool overwrite,
                           unsigned mode = 0644);

}  // namespace flexid::datasets
