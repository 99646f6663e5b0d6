// Linked into every test executable: gives the process a temporary folder of its own
// (TEST_TMPDIR, which ::testing::TempDir() returns), removed at exit. ctest runs the tests in
// parallel, one process each; tests that wrote fixed names under /tmp (a test robot's meshes,
// a table mesh) raced each other: one test truncated a file another was reading.
#include <stdlib.h>

#include <filesystem>
#include <string>

namespace {

struct UniqueTempDir {
  std::string path;
  UniqueTempDir() {
    char pattern[] = "/tmp/shelly-test-XXXXXX";
    if (mkdtemp(pattern) == nullptr) return;  // keep gtest's default then
    path = pattern;
    setenv("TEST_TMPDIR", (path + "/").c_str(), 1);
  }
  ~UniqueTempDir() {
    std::error_code ec;
    if (!path.empty()) std::filesystem::remove_all(path, ec);
  }
};

const UniqueTempDir g_temp_dir;

}  // namespace
