// Files phomo reads and writes whole.
//
// Results written so that a kill at any instant leaves either the old complete file or
// the new complete one under its name, never a half-written one: the writer writes a
// temporary file beside the target (same directory, same extension, so that codecs
// chosen by extension still apply), which is then renamed over it.
#pragma once

#include <cstddef>
#include <functional>
#include <string>

namespace phomo {

// write(tmp) writes the whole file at tmp and returns false (or throws) on failure; on
// success tmp is renamed to path. Throws std::runtime_error naming path on any failure
// (the temporary file is removed; the old file, if any, is untouched).
void write_atomically(const std::string& path, const std::function<bool(const std::string& tmp)>& write);

// A whole directory built aside (fill(tmp_dir)) and renamed over `dir`: the old one, if
// any, is moved away and removed once the new one is in place. On failure the partial
// one is removed and `dir` is left as it was.
void write_directory_atomically(const std::string& dir, const std::function<void(const std::string& tmp_dir)>& fill);

// The text written aside and renamed.
void write_text_atomically(const std::string& path, const std::string& text);

// The limit of a configuration or calibration file: a few kilobytes are real; a file past this
// is a mistake (a log, /dev/zero), refused before it fills the memory.
constexpr std::size_t kMaxSettingsFile = 1 << 20;

// The whole of a regular file of at most max_bytes. Throws std::runtime_error naming the path
// and `what` ("config file", "camera file") when it cannot be opened, is not a regular file
// (a directory, a device, a FIFO) or is larger than max_bytes (the limit named).
std::string read_bounded(const std::string& path, std::size_t max_bytes, const std::string& what);

}  // namespace phomo
