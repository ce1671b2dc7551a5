#include "atomic_file.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace phomo {

void write_atomically(const std::string& path, const std::function<bool(const std::string& tmp)>& write) {
  namespace fs = std::filesystem;
  const fs::path p(path);
  const fs::path tmp = p.parent_path() / ("." + p.stem().string() + ".part-" + std::to_string(getpid()) + p.extension().string());
  bool ok = false;
  try {
    ok = write(tmp.string());
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  if (!ok) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path + ": cannot write");
  }
  fs::rename(tmp, p, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path + ": cannot rename into place (" + ec.message() + ")");
  }
}

void write_directory_atomically(const std::string& dir, const std::function<void(const std::string& tmp_dir)>& fill) {
  namespace fs = std::filesystem;
  const fs::path final_dir = fs::absolute(dir).lexically_normal();
  const fs::path name = final_dir.filename().empty() ? final_dir.parent_path().filename() : final_dir.filename();
  const fs::path parent = final_dir.filename().empty() ? final_dir.parent_path().parent_path() : final_dir.parent_path();
  fs::create_directories(parent);
  const std::string pid = std::to_string(getpid());
  const fs::path tmp = parent / ("." + name.string() + ".part-" + pid);
  const fs::path old = parent / ("." + name.string() + ".old-" + pid);
  // parts and old copies of killed runs (their process gone) are removed
  for (const char* kind : {".part-", ".old-"}) {
    const std::string prefix = "." + name.string() + kind;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(parent, ec)) {
      const std::string f = e.path().filename().string();
      if (f.rfind(prefix, 0) != 0) continue;
      const std::string other = f.substr(prefix.size());
      if (!other.empty() && other.find_first_not_of("0123456789") == std::string::npos && !fs::exists("/proc/" + other))
        fs::remove_all(e.path(), ec);
    }
  }
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  try {
    fill(tmp.string());
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
  if (fs::exists(parent / name)) fs::rename(parent / name, old);
  fs::rename(tmp, parent / name);
  std::error_code ec;
  fs::remove_all(old, ec);
}

void write_text_atomically(const std::string& path, const std::string& text) {
  write_atomically(path, [&](const std::string& tmp) {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    f.flush();
    return static_cast<bool>(f);
  });
}

}  // namespace phomo

namespace phomo {

std::string read_bounded(const std::string& path, std::size_t max_bytes, const std::string& what) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw std::runtime_error(path + ": cannot read " + what + " (no such file)");
  if (!fs::is_regular_file(st))
    throw std::runtime_error(path + ": cannot read " + what + " (not a regular file: a directory, a device or a pipe)");
  std::ifstream f(path, std::ios::binary);
  if (!f.good()) throw std::runtime_error(path + ": cannot read " + what + " (cannot open it)");
  // read one byte past the limit: a file that grows while read is caught too
  std::string text(max_bytes + 1, '\0');
  f.read(text.data(), static_cast<std::streamsize>(text.size()));
  const std::size_t got = static_cast<std::size_t>(f.gcount());
  if (got > max_bytes)
    throw std::runtime_error(path + ": " + what + " larger than " + std::to_string(max_bytes) +
                             " bytes: not a " + what + " (the limit of phomo's readers)");
  if (f.bad()) throw std::runtime_error(path + ": cannot read " + what + " (read error)");
  text.resize(got);
  return text;
}

}  // namespace phomo
