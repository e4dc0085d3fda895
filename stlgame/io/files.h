// Whole-file reads and atomic writes: every file stlgame writes (run folders, checkpoints,
// exported policies, results) goes through write_file_atomic.
#pragma once

#include <string>

namespace stlgame::io {

// Whole file as a string, or UserError naming the path.
std::string read_text_file(const std::string& path);

// Writes `text` (any bytes) to `path` atomically: a temporary file in the same folder,
// fsync'd, then renamed over the target. A failure (full disk, unwritable folder) is a
// UserError and leaves any earlier file at `path` untouched.
void write_file_atomic(const std::string& path, const std::string& text);

}  // namespace stlgame::io
