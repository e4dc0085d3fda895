// Whole-file reads and atomic writes: every file stlgame writes (run folders, checkpoints,
// exported policies, results) goes through write_file_atomic. And the checks on paths that
// the commands make before they start work.
#pragma once

#include <string>

namespace stlgame::io {

// Whole file as a string, or UserError naming the path.
std::string read_text_file(const std::string& path);

// Writes `text` (any bytes) to `path` atomically: a temporary file in the same folder,
// fsync'd, then renamed over the target. A failure (full disk, unwritable folder) is a
// UserError and leaves any earlier file at `path` untouched.
void write_file_atomic(const std::string& path, const std::string& text);

bool path_exists(const std::string& path);
bool is_dir(const std::string& path);
// mkdir -p: `path` and any missing parents; UserError naming the folder otherwise.
void make_dirs(const std::string& path);
// Refuses an output file path that cannot be written (empty, a folder, or in a folder that
// is missing or not writable), naming `flag`; commands call it before any work is done.
void check_writable(const std::string& path, const std::string& flag);

}  // namespace stlgame::io
