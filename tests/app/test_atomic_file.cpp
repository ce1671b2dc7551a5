// Results written aside and renamed: the old file or directory is whole until the new one
// replaces it, and a failed writer leaves it untouched with no temporary file behind.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "atomic_file.hpp"

namespace fs = std::filesystem;

namespace {
std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
fs::path fresh(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) / ("phomo_atomic_" + std::to_string(getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
std::size_t entries(const fs::path& d) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(d)) ++n;
  return n;
}
}  // namespace

TEST(AtomicFile, ReplacesWholeOrNotAtAll) {
  const fs::path d = fresh("file");
  const fs::path p = d / "summary.json";
  phomo::write_text_atomically(p.string(), "old\n");
  EXPECT_EQ(slurp(p), "old\n");
  EXPECT_THROW(phomo::write_atomically(p.string(),
                                       [](const std::string& tmp) {
                                         std::ofstream(tmp) << "half";
                                         return false;  // the writer failed midway
                                       }),
               std::runtime_error);
  EXPECT_EQ(slurp(p), "old\n");
  EXPECT_THROW(phomo::write_atomically(p.string(),
                                       [](const std::string& tmp) -> bool {
                                         std::ofstream(tmp) << "half";
                                         throw std::runtime_error("killed");
                                       }),
               std::runtime_error);
  EXPECT_EQ(slurp(p), "old\n");
  EXPECT_EQ(entries(d), 1u) << "no temporary file left behind";
  std::string seen;
  phomo::write_atomically(p.string(), [&](const std::string& tmp) {
    seen = tmp;
    std::ofstream(tmp) << "new\n";
    return true;
  });
  EXPECT_EQ(slurp(p), "new\n");
  EXPECT_EQ(fs::path(seen).extension(), ".json") << "same extension: codecs chosen by it still apply";
  EXPECT_EQ(fs::path(seen).parent_path(), d) << "same directory: the rename cannot cross filesystems";
}

TEST(AtomicFile, DirectoryIsSwappedWholeOrNotAtAll) {
  const fs::path d = fresh("dir");
  const fs::path out = d / "report";
  phomo::write_directory_atomically(out.string(), [](const std::string& t) {
    std::ofstream(t + "/index.html") << "old";
    std::ofstream(t + "/a.png") << "A";
  });
  EXPECT_THROW(phomo::write_directory_atomically(out.string(),
                                                 [](const std::string& t) {
                                                   std::ofstream(t + "/index.html") << "new";
                                                   throw std::runtime_error("failed before a.png");
                                                 }),
               std::runtime_error);
  EXPECT_EQ(slurp(out / "index.html"), "old");
  EXPECT_EQ(slurp(out / "a.png"), "A");
  EXPECT_EQ(entries(d), 1u);
  phomo::write_directory_atomically(out.string() + "/", [](const std::string& t) { std::ofstream(t + "/index.html") << "new"; });
  EXPECT_EQ(slurp(out / "index.html"), "new");
  EXPECT_FALSE(fs::exists(out / "a.png")) << "the new directory replaces the old, nothing of the old is mixed in";
  EXPECT_EQ(entries(d), 1u);
}
